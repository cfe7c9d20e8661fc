//! The lighting model on the CPU, in f64: the reference every GPU result is held to.
//!
//! This is the same formula, with the same guards, as `glsl/lighting.glsl`; docs/equations.md maps each
//! seed equation to both. Everything is in view space: the viewer sits at the origin, so the
//! unit vector to the viewer is `v = normalize(-p)`.
//!
//! Per light (seed: "Phong Lighting Model", OpenGL's convention that attenuation and the spot
//! factor scale all three terms):
//!
//! ```text
//! I = att * spot * ( k_a L_a + k_d max(0, l.n) L_d + [l.n > 0] k_s max(0, r.v)^alpha L_s )
//! att  = 1 / max((a d + b) d + c, ATTENUATION_FLOOR)          (point, spot; 1 otherwise)
//! spot = (l0 . -l)^e if l0 . -l >= cos(theta), else 0          (spot; 1 otherwise)
//! r.v  = (2 (l.n) n - l) . v     (Phong)     or     n . h, h = (l+v)/|l+v|   (Blinn-Phong)
//! ```
//!
//! Guards: `x^e` is 0 for `x <= 0` (lavapipe's pow(0, 0) is 0, Rust's is 1: neither is relied
//! on); `normalize(0)` is the zero vector, never NaN; specular is gated on `l.n > 0` so a light
//! behind the surface gives no highlight. Lengths and unit vectors divide by the largest
//! component before squaring (`dir_and_length`), so nothing overflows or underflows for
//! vectors f32 can hold (lavapipe's `length()` squares first: it overflows above ~1.8e19 and
//! underflows below ~1e-19); the falloff is evaluated as `(a d + b) d + c`, which gives 0, not
//! NaN, when `a = 0` and `d^2` would overflow.

use glam::DVec3;

use crate::math::{dir_and_length, normalize_or_zero};
use crate::scene::{Attenuation, Light, LightColor, Material, SpecularModel};

/// Smallest attenuation denominator: keeps `1 / (a d^2 + b d + c)` finite when `c = 0` and
/// the surface point coincides with the light.
pub const ATTENUATION_FLOOR: f64 = 1e-30;

/// `x^e` for `x > 0`, else 0 (the one `pow` guard shared with GLSL).
pub fn pow_pos(x: f64, e: f64) -> f64 {
    if x > 0.0 {
        x.powf(e)
    } else {
        0.0
    }
}

/// What one light sends towards a surface point: the per-light part of the model that the
/// reference's value ([`light_interval`]) and the error ledger's bounds
/// (`knob_error::moved`) share, so the two cannot drift apart. (The GPU twin is
/// glsl/lighting.glsl; the far field's kernel is an expansion of the same falloff,
/// `far_field.rs`.)
pub enum Arrival<'a> {
    /// An ambient light: `k_a I` everywhere.
    Ambient(DVec3),
    Incident(Incident<'a>),
}

/// A point, spot or directional light as seen from the surface point.
pub struct Incident<'a> {
    /// Where the light sits (point, spot; `None`: directional).
    pub position: Option<DVec3>,
    /// Unit vector from the point towards the light, and the distance (infinite for a
    /// directional light).
    pub l: DVec3,
    pub d: f64,
    /// The falloff's coefficients (point, spot).
    pub attenuation: Option<&'a Attenuation>,
    pub color: &'a LightColor,
    /// Spot: its unit axis `l0`, `cos(theta)` and the exponent.
    pub cone: Option<(DVec3, f64, f64)>,
}

impl Incident<'_> {
    /// The falloff at the light's distance (1 without one).
    pub fn falloff(&self) -> f64 {
        self.attenuation.map_or(1.0, |a| falloff(a, self.d))
    }
}

/// What `light` sends towards the view-space point `p`.
pub fn arrival(light: &Light, p: DVec3) -> Arrival<'_> {
    match light {
        Light::Ambient { intensity } => Arrival::Ambient(*intensity),
        Light::Point {
            position,
            color,
            attenuation,
        } => {
            let (l, d) = dir_and_length(*position - p);
            Arrival::Incident(Incident {
                position: Some(*position),
                l,
                d,
                attenuation: Some(attenuation),
                color,
                cone: None,
            })
        }
        Light::Spot {
            position,
            direction,
            color,
            attenuation,
            cutoff_deg,
            exponent,
        } => {
            let (l, d) = dir_and_length(*position - p);
            let cone = (*direction, cutoff_deg.to_radians().cos(), *exponent);
            Arrival::Incident(Incident {
                position: Some(*position),
                l,
                d,
                attenuation: Some(attenuation),
                color,
                cone: Some(cone),
            })
        }
        Light::Directional { direction, color } => Arrival::Incident(Incident {
            position: None,
            l: -*direction, // eq:directional
            d: f64::INFINITY,
            attenuation: None,
            color,
            cone: None,
        }),
    }
}

/// The cosine the specular term raises to the shininess: `r.v` with `r = 2 (n.l) n - l`
/// (Phong, `nl` = `n.l`) or `n.h` with `h = (l + v) / |l + v|` (Blinn-Phong).
pub fn specular_cosine(model: SpecularModel, n: DVec3, l: DVec3, v: DVec3, nl: f64) -> f64 {
    match model {
        SpecularModel::Phong => (2.0 * nl * n - l).dot(v), // eq:reflection
        SpecularModel::Blinn => n.dot(normalize_or_zero(l + v)), // eq:blinn
    }
}

/// `1 / max((a d + b) d + c, ATTENUATION_FLOOR)` at distance `d`, times the range window
/// where the light has a range.
pub fn falloff(a: &Attenuation, d: f64) -> f64 {
    let att = 1.0 / ((a.a * d + a.b) * d + a.c).max(ATTENUATION_FLOOR); // eq:falloff
    att * a.range.map_or(1.0, |r| range_window(d, r))
}

/// The range window `W(d) = clamp(1 - (d/R)^4, 0, 1)^2`: 1 at the light, 0 from `d = R` on,
/// with zero slope there (no visible edge).
pub fn range_window(d: f64, r: f64) -> f64 {
    let x = d / r;
    if x >= 1.0 {
        return 0.0; // (also for d = inf)
    }
    let x2 = x * x;
    let w = 1.0 - x2 * x2; // eq:range-window
    w * w
}

/// The reference value of a pixel as an interval `[lo, hi]` per channel, plus the f64 value.
///
/// Three tests in the model are discontinuous: inside/outside a spot cone, the specular gate
/// `l.n > 0`, and `max(0, r.v)^0`. Where a test's argument lies within `eps` of its threshold,
/// f32 arithmetic may legitimately decide it the other way, so the interval spans both
/// outcomes. With `eps = 0`, `lo == value == hi`.
///
/// It also carries this pixel's own error terms, from which `check` builds the pixel's
/// tolerance (instead of one tolerance from the whole scene's largest exponent):
/// - `pow_err`: the absolute error f32's `pow` may add, per Vulkan's precision rules
///   (`ln2 * e * 2^-21` relative), summed over the terms each `pow` scales: every light's
///   specular term with the material's shininess, and every spot light's whole contribution
///   with its exponent;
/// - `spec_alpha`: the sum of each light's specular term times the shininess, the scale at
///   which a perturbed normal (rasterization) moves a highlight;
/// - `knob`: how far each lossy knob may move the value (`crate::knob_error`; zero unless
///   asked for).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Shaded {
    pub value: DVec3,
    pub lo: DVec3,
    pub hi: DVec3,
    pub pow_err: DVec3,
    pub spec_alpha: DVec3,
    pub knob: KnobErrors,
    /// A vertex-lit pixel: the largest magnitude of the vertex colours its triangle
    /// interpolates (0 where lit per fragment). The rasterizer's f32 interpolation errs by
    /// a few ulps of it, not of the interpolated value: near a vertex at a light (a colour of
    /// 1e30 beside ones of 1) that is most of the error (`Tolerance::interp_scale`).
    pub vertex_max: DVec3,
}

/// Per channel, the most each lossy knob may move a pixel's value, in output radiance
/// (docs/accuracy.md, "The error ledger"): what `check` allows beyond f32's tolerance when
/// the frame uses that knob, and what `max_error` plans with. Zero where not computed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KnobErrors {
    /// `normals = "oct16"` and `"oct8"`: the decoded normal off by up to the format's worst angle.
    pub oct16: DVec3,
    pub oct8: DVec3,
    /// `positions = "depth"`: the point rebuilt on the pixel's ray.
    pub depth: DVec3,
    /// `precision = "f16"`: `shade_light` in f16 arithmetic.
    pub f16: DVec3,
    /// The rounding of the inputs themselves (view-space point, normal, light position) and
    /// of each operation, in f32 and in f64: what the lighting's own arithmetic may move the
    /// value by however it sums (`knob_error::rounding_perturb`). Near a singular light (one a few
    /// ulps from the surface) it is what f32 cannot reach.
    pub rounding32: DVec3,
    pub rounding64: DVec3,
}

impl Shaded {
    /// Adds `c` term by term (a sum of lights' contributions).
    pub fn add(&mut self, c: &Shaded) {
        self.value += c.value;
        self.lo += c.lo;
        self.hi += c.hi;
        self.pow_err += c.pow_err;
        self.spec_alpha += c.spec_alpha;
        self.knob.add(&c.knob);
        self.vertex_max = self.vertex_max.max(c.vertex_max);
    }
}

impl KnobErrors {
    /// Every term through `f`.
    pub fn map(&self, f: impl Fn(DVec3) -> DVec3) -> KnobErrors {
        KnobErrors {
            oct16: f(self.oct16),
            oct8: f(self.oct8),
            depth: f(self.depth),
            f16: f(self.f16),
            rounding32: f(self.rounding32),
            rounding64: f(self.rounding64),
        }
    }

    pub fn add(&mut self, o: &KnobErrors) {
        self.oct16 += o.oct16;
        self.oct8 += o.oct8;
        self.depth += o.depth;
        self.f16 += o.f16;
        self.rounding32 += o.rounding32;
        self.rounding64 += o.rounding64;
    }
}

/// Relative error Vulkan allows f32 `pow(x, e)`: `exp2(e log2 x)` with log2 good to 2^-21.
pub fn pow_rel_error(e: f64) -> f64 {
    std::f64::consts::LN_2 * e.abs() * 2f64.powi(-21)
}

/// Lighting of one surface point: the sum of every light's contribution.
pub fn shade(lights: &[Light], m: &Material, p: DVec3, n: DVec3, model: SpecularModel) -> DVec3 {
    shade_interval(lights, m, p, n, model, 0.0).value
}

/// [`shade`] with the interval of [`Shaded`] for tests within `eps` of their thresholds.
pub fn shade_interval(
    lights: &[Light],
    m: &Material,
    p: DVec3,
    n: DVec3,
    model: SpecularModel,
    eps: f64,
) -> Shaded {
    shade_interval_of(lights, m, p, n, model, eps)
}

/// [`shade_interval`] over any sequence of lights, summed in its order.
pub fn shade_interval_of<'a>(
    lights: impl IntoIterator<Item = &'a Light>,
    m: &Material,
    p: DVec3,
    n: DVec3,
    model: SpecularModel,
    eps: f64,
) -> Shaded {
    let v = normalize_or_zero(-p);
    let mut out = Shaded::default();
    for light in lights {
        out.add(&contribution(light, m, p, n, v, model, eps));
    }
    out
}

/// One light's contribution at `(p, n)` with its interval (no knob errors): what
/// [`shade_interval_of`] sums.
pub fn light_interval(
    light: &Light,
    m: &Material,
    p: DVec3,
    n: DVec3,
    model: SpecularModel,
    eps: f64,
) -> Shaded {
    contribution(light, m, p, n, normalize_or_zero(-p), model, eps)
}

/// Decisions of the three discontinuous tests for one light and surface point.
#[derive(Clone, Copy)]
struct Tests {
    inside_cone: bool,
    front: bool,
    spec_positive: bool,
}

fn contribution(
    light: &Light,
    m: &Material,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    model: SpecularModel,
    eps: f64,
) -> Shaded {
    let at = match arrival(light, p) {
        Arrival::Ambient(intensity) => {
            let c = m.ka * intensity; // eq:ambient-light
            return Shaded {
                value: c,
                lo: c,
                hi: c,
                ..Default::default()
            };
        }
        Arrival::Incident(at) => at,
    };
    let (l, att, color) = (at.l, at.falloff(), at.color);
    let spot_cos = |axis: DVec3| axis.dot(-l); // eq:spot-cone
    let cone = at
        .cone
        .map(|(axis, cos_theta, e)| (spot_cos(axis), cos_theta, e));
    let nl = n.dot(l); // eq:lambert-cos
    let rv = specular_cosine(model, n, l, v, nl);
    let eval = |t: Tests| -> DVec3 {
        let spot = match cone {
            Some((cos_phi, _, e)) if t.inside_cone => pow_pos(cos_phi, e), // eq:spot-falloff
            Some(_) => 0.0,
            None => 1.0,
        };
        let spec = if t.front && t.spec_positive {
            rv.max(0.0).powf(m.shininess) // eq:specular-pow
        } else {
            0.0
        };
        let ambient = m.ka * color.ambient; // eq:light-ambient-term
        let diffuse = m.kd * nl.max(0.0) * color.diffuse; // eq:lambert
        let specular = m.ks * spec * color.specular; // eq:specular
        let s = att * spot;
        if s > 0.0 {
            s * (ambient + diffuse + specular)
        } else {
            DVec3::ZERO
        }
    };
    let natural = Tests {
        inside_cone: cone.is_none_or(|(cos_phi, cos_theta, _)| cos_phi >= cos_theta),
        front: nl > 0.0,
        spec_positive: rv > 0.0,
    };
    let value = eval(natural);
    let ambiguous = [
        cone.is_some_and(|(cos_phi, cos_theta, _)| (cos_phi - cos_theta).abs() <= eps),
        nl.abs() <= eps,
        // max(0, r.v)^alpha only jumps at r.v = 0 when alpha = 0.
        m.shininess == 0.0 && rv.abs() <= eps,
    ];
    // This light's share of the pixel's own error terms (see `Shaded`), counting a term
    // wherever it is on, or on at either end of an ambiguous test.
    let (pow_err, spec_alpha) = {
        let cone_on = natural.inside_cone || ambiguous[0];
        let spot = match cone {
            Some((cos_phi, _, e)) if cone_on => pow_pos(cos_phi, e),
            Some(_) => 0.0,
            None => 1.0,
        };
        let s = att * spot;
        let spec_on = (natural.front || ambiguous[1]) && rv > 0.0;
        let spec = if spec_on { rv.powf(m.shininess) } else { 0.0 };
        let specular = s * m.ks * spec * color.specular;
        let all = s * (m.ka * color.ambient + m.kd * nl.abs() * color.diffuse) + specular;
        let spot_e = cone.map_or(0.0, |(_, _, e)| e);
        (
            specular * pow_rel_error(m.shininess) + all * pow_rel_error(spot_e),
            specular * m.shininess,
        )
    };
    let (mut lo, mut hi) = (value, value);
    if ambiguous.iter().any(|&a| a) {
        for bits in 0..8u32 {
            let pick = |k: usize, nat: bool| {
                if ambiguous[k] {
                    bits & (1 << k) != 0
                } else {
                    nat
                }
            };
            let c = eval(Tests {
                inside_cone: pick(0, natural.inside_cone),
                front: pick(1, natural.front),
                spec_positive: pick(2, natural.spec_positive),
            });
            lo = lo.min(c);
            hi = hi.max(c);
        }
    }
    Shaded {
        value,
        lo,
        hi,
        pow_err,
        spec_alpha,
        knob: KnobErrors::default(),
        vertex_max: DVec3::ZERO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_neither_overflow_nor_underflow() {
        for (v, len) in [
            (DVec3::new(3e300, 4e300, 0.0), 5e300),
            (DVec3::new(0.0, -3e-300, 4e-300), 5e-300),
            (DVec3::new(2.0, 0.0, 0.0), 2.0),
        ] {
            let (u, d) = dir_and_length(v);
            assert!((d / len - 1.0).abs() < 1e-15, "{v}: {d}");
            assert!((u.length() - 1.0).abs() < 1e-15 && (u * d - v).length() <= 1e-15 * len);
        }
        assert_eq!(dir_and_length(DVec3::ZERO), (DVec3::ZERO, 0.0));
        assert_eq!(dir_and_length(DVec3::new(f64::NAN, 0.0, 0.0)).1, 0.0);
    }

    #[test]
    fn a_far_light_without_quadratic_term_is_not_nan() {
        // (a d + b) d + c with a = 0: d^2 never forms, so no 0 * Inf.
        let far = DVec3::new(0.0, 1e200, 0.0);
        let towards = |a: Attenuation| {
            let light = Light::Point {
                position: far,
                color: LightColor {
                    ambient: DVec3::ONE,
                    diffuse: DVec3::ONE,
                    specular: DVec3::ONE,
                },
                attenuation: a,
            };
            match arrival(&light, DVec3::ZERO) {
                Arrival::Incident(at) => (at.l, at.falloff()),
                Arrival::Ambient(_) => unreachable!(),
            }
        };
        let (l, att) = towards(Attenuation {
            a: 0.0,
            b: 0.0,
            c: 1.0,
            range: None,
        });
        assert_eq!((l, att), (DVec3::Y, 1.0));
        let (_, att) = towards(Attenuation {
            a: 1.0,
            b: 0.0,
            c: 1.0,
            range: None,
        });
        assert!((0.0..1e-300).contains(&att), "{att}");
    }
    use crate::scene::LightColor;

    fn mat() -> Material {
        Material {
            name: "m".into(),
            ka: DVec3::new(0.1, 0.2, 0.3),
            kd: DVec3::new(0.5, 0.6, 0.7),
            ks: DVec3::new(0.9, 0.8, 0.7),
            shininess: 10.0,
        }
    }

    fn white(a: f64) -> LightColor {
        LightColor {
            ambient: DVec3::splat(a),
            diffuse: DVec3::ONE,
            specular: DVec3::ONE,
        }
    }

    #[test]
    fn ambient_is_ka_times_la() {
        let l = [Light::Ambient {
            intensity: DVec3::new(1.0, 2.0, 4.0),
        }];
        let c = shade(
            &l,
            &mat(),
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::Z,
            SpecularModel::Phong,
        );
        assert_eq!(c, DVec3::new(0.1, 0.4, 1.2));
    }

    #[test]
    fn point_light_hand_computed() {
        // Surface at (0,0,-2) facing +Z; light at (0,1,-1): l = (0,1,1)/sqrt2, d = sqrt2.
        let light = Light::Point {
            position: DVec3::new(0.0, 1.0, -1.0),
            color: white(0.5),
            attenuation: Attenuation {
                a: 1.0,
                b: 1.0,
                c: 1.0,
                range: None,
            },
        };
        let p = DVec3::new(0.0, 0.0, -2.0);
        let s2 = 2f64.sqrt();
        let att = 1.0 / (2.0 + s2 + 1.0);
        let nl = 1.0 / s2;
        // Phong: r = 2 (l.n) n - l = (0, -1, 1)/sqrt2, v = (0, 0, 1): r.v = 1/sqrt2.
        let spec = (1.0 / s2).powf(10.0);
        let m = mat();
        let expect = att * (m.ka * 0.5 + m.kd * nl + m.ks * spec);
        let got = shade(
            std::slice::from_ref(&light),
            &m,
            p,
            DVec3::Z,
            SpecularModel::Phong,
        );
        assert!(
            (got - expect).abs().max_element() < 1e-15,
            "{got} vs {expect}"
        );
        // Blinn: h = normalize(l + v) = normalize(0, 1/sqrt2, 1 + 1/sqrt2); n.h = h.z.
        let h = DVec3::new(0.0, 1.0 / s2, 1.0 + 1.0 / s2).normalize();
        let expect_b = att * (m.ka * 0.5 + m.kd * nl + m.ks * h.z.powf(10.0));
        let got_b = shade(&[light], &m, p, DVec3::Z, SpecularModel::Blinn);
        assert!((got_b - expect_b).abs().max_element() < 1e-15);
    }

    #[test]
    fn spot_cone_and_falloff() {
        let spot = |cutoff: f64| Light::Spot {
            position: DVec3::new(0.0, 0.0, 0.0),
            direction: DVec3::NEG_Z,
            color: white(0.0),
            attenuation: Attenuation::NONE,
            cutoff_deg: cutoff,
            exponent: 2.0,
        };
        // Point at (1, 0, -1): angle 45 degrees off axis, cos phi = 1/sqrt2.
        let p = DVec3::new(1.0, 0.0, -1.0);
        let n = DVec3::new(-1.0, 0.0, 1.0).normalize(); // faces the light: l.n = 1
        let m = Material {
            ks: DVec3::ZERO,
            ..mat()
        };
        let inside = shade(&[spot(50.0)], &m, p, n, SpecularModel::Phong);
        assert!((inside - m.kd * 0.5).abs().max_element() < 1e-15); // (1/sqrt2)^2 = 0.5
        let outside = shade(&[spot(40.0)], &m, p, n, SpecularModel::Phong);
        assert_eq!(outside, DVec3::ZERO);
        // Exactly on the cone (45 deg): the interval spans both sides.
        let edge = shade_interval(&[spot(45.0)], &m, p, n, SpecularModel::Phong, 1e-9);
        assert_eq!(edge.lo, DVec3::ZERO);
        assert!((edge.hi - m.kd * 0.5).abs().max_element() < 1e-12);
    }

    #[test]
    fn directional_light_behind_gives_no_specular() {
        let l = [Light::Directional {
            direction: DVec3::new(0.0, 0.0, 1.0), // travels towards +Z: hits the back
            color: white(0.25),
        }];
        let c = shade(
            &l,
            &mat(),
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::Z,
            SpecularModel::Blinn,
        );
        assert_eq!(c, mat().ka * 0.25);
    }

    #[test]
    fn guards_never_make_nan() {
        let l = [Light::Point {
            position: DVec3::ZERO,
            color: white(1.0),
            attenuation: Attenuation {
                a: 1.0,
                b: 0.0,
                c: 0.0,
                range: None,
            },
        }];
        // Surface at the light and at the eye: every vector is zero.
        let m = Material {
            shininess: 0.0,
            ..mat()
        };
        for model in [SpecularModel::Phong, SpecularModel::Blinn] {
            let c = shade(&l, &m, DVec3::ZERO, DVec3::Z, model);
            assert!(c.is_finite(), "{c}");
        }
        assert_eq!(pow_pos(0.0, 0.0), 0.0);
        assert_eq!(pow_pos(-1.0, 2.0), 0.0);
    }
}
