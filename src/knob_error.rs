//! How far each lossy knob may move a pixel's value: the error models of the ledger
//! (docs/accuracy.md, "The error ledger", derives each one).
//!
//! Every lossy knob perturbs some inputs of one light's contribution
//!
//! ```text
//! C = s (A + D max(0, n.l) + S [n.l > 0] max(0, x)^alpha),   s = att * spot,
//! A = k_a L_a, D = k_d L_d, S = k_s L_s,   x = r.v (Phong) or n.h (Blinn)
//! ```
//!
//! by a bounded amount: the normal by an angle (`normals = "oct16"`, `"oct8"`), the shading
//! point by a distance (`positions = "depth"`), every input and operation by f16's rounding
//! (`precision = "f16"`). C is nondecreasing in each of s, n.l and x (all factors are >= 0),
//! so the perturbed C lies between C evaluated with each of them at its lowest and at its
//! highest; the knob's error at this light is the larger distance from the exact C to either
//! end. A pixel's error is at most the sum over its lights (each light's perturbation is
//! bounded on its own; the sum's own f32 rounding stays in `check`'s tolerance).

use glam::DVec3;

use crate::lighting::{falloff, light_interval, pow_pos, KnobErrors, Shaded};
use crate::scene::{Light, Material, SpecularModel};

/// Which knob errors a reference computes (each costs about one more light evaluation).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Needs {
    pub oct16: bool,
    pub oct8: bool,
    /// `positions = "depth"`: the frame's ray sum (see [`depth_displacement`]).
    pub depth: Option<f64>,
    pub f16: bool,
    /// The inputs' rounding (`rounding_perturb`), with the magnitude the view-space point is
    /// rounded relative to at this point (`point_scale`, see [`point_scale`]; 0: `|p|`).
    pub rounding: bool,
    pub point_scale: f64,
}

impl Needs {
    pub const NONE: Needs = Needs {
        oct16: false,
        oct8: false,
        depth: None,
        f16: false,
        rounding: false,
        point_scale: 0.0,
    };

    pub fn any(&self) -> bool {
        self.oct16 || self.oct8 || self.depth.is_some() || self.f16 || self.rounding
    }

    /// These needs at a point whose vertex transform's terms reach `scale`.
    pub fn at_scale(&self, scale: f64) -> Needs {
        Needs {
            point_scale: scale,
            ..*self
        }
    }

    /// Both sets of errors.
    pub fn union(&self, o: &Needs) -> Needs {
        Needs {
            oct16: self.oct16 || o.oct16,
            oct8: self.oct8 || o.oct8,
            depth: self.depth.or(o.depth),
            f16: self.f16 || o.f16,
            rounding: self.rounding || o.rounding,
            point_scale: self.point_scale.max(o.point_scale),
        }
    }
}

/// f16's unit roundoff (half an ulp of 1) and smallest normal number.
pub const F16_U: f64 = 1.0 / 2048.0;
pub const F16_MIN_NORMAL: f64 = 6.103515625e-5;
/// The largest finite f16.
pub const F16_MAX: f64 = 65504.0;
/// f32's unit roundoff.
const F32_U: f64 = 1.0 / 16_777_216.0;

/// The worst angle, in radians, between a unit normal and its octahedral encoding with
/// `bits` per component, decoded: the snorm step `1 / (2^(bits-1) - 1)` rounds each of the two
/// coordinates by at most half of it, `h`; the decoded direction is `w / |w|` with
/// `w = (x, y, 1 - |x| - |y|)` (or its fold, an isometry of the plane), so `|dw| <= sqrt(6) h`
/// and `|w| >= 1/sqrt(3)`: the angle is at most `sqrt(18) h`, plus the f32 rounding of the
/// encode and decode (1e-6). oct16: 6.57e-5 (0.0038 degrees), oct8: 0.0167 (0.957 degrees);
/// measured over 200k directions 0.0037 and 0.94 (`gpu::encoding::tests`).
pub fn oct_worst_angle(bits: u32) -> f64 {
    let h = 0.5 / ((1u64 << (bits - 1)) - 1) as f64;
    18f64.sqrt() * h + 1e-6
}

/// How far `positions = "depth"` may move the view-space point `p`: the ray through a pixel
/// centre is `(a_x x + b_x, a_y y + b_y, -1)` from f32 constants, each product and sum
/// rounded (`2 u (|a_x x| + |b_x|)` per component, `u` f32's roundoff), times the depth
/// (one more rounding of each coordinate). `ray_sum` bounds `|a_x x| + |b_x| + |a_y y| +
/// |b_y|` over the image; twice the sum of these terms, for the roundings not modelled
/// one by one.
pub fn depth_displacement(p: DVec3, ray_sum: f64) -> f64 {
    4.0 * F32_U * (p.z.abs() * ray_sum + p.x.abs() + p.y.abs())
}

/// The frame's `ray_sum` for [`depth_displacement`], from the pixel rays of
/// `geometry::pixel_rays`, `[a_x, b_x, a_y, b_y]`, over a `width x height` image.
pub fn ray_sum(rays: [f64; 4], width: u32, height: u32) -> f64 {
    rays[0].abs() * width as f64 + rays[1].abs() + rays[2].abs() * height as f64 + rays[3].abs()
}

/// A bounded perturbation of one light's inputs (see the module's comment).
#[derive(Clone, Copy, Debug, Default)]
struct Perturb {
    /// Chord by which the unit normal may turn.
    dn: f64,
    /// Distance by which the point may move relative to the light (and relative to the
    /// viewer: `dp_view`).
    dp: f64,
    dp_view: f64,
    /// Chords by which `l`, `v` (and `h`) may turn beyond what `dp` explains (rounding).
    dl: f64,
    dv: f64,
    /// Error of the spot's `l0 . -l` beyond `dl`.
    dcos: f64,
    /// Relative error of the falloff, and of the products that make `C`.
    rel_att: f64,
    rel_out: f64,
    /// f16 `pow`: `Some(u)` for Vulkan's rule `exp2(e log2 x)` at f16 (see [`pow_factor`]).
    pow_u: Option<f64>,
    /// Values below this may be flushed to zero (0: none are).
    floor: f64,
    /// The largest falloff the arithmetic can represent (the f16 floor of `q`).
    att_max: f64,
    /// Whether the perturbed `x` stays <= 1 (exact arithmetic on unit vectors; f16's does not).
    clamp_unit: bool,
    /// Inputs or results beyond this are infinite (f16's range).
    overflow: f64,
}

impl Perturb {
    /// `x^e` at the low (`hi` false) or high end of what the arithmetic may return for it.
    fn pow_end(&self, x: f64, e: f64, hi: bool) -> f64 {
        let f = self.pow_u.map_or((1.0, 1.0), |u| pow_factor(x, e, u));
        pow_pos(x, e) * if hi { f.1 } else { f.0 }
    }

    /// The largest a cosine `c` moved by up to `d` may become.
    fn top(&self, c: f64, d: f64) -> f64 {
        if self.clamp_unit {
            (c + d).min(1.0)
        } else {
            c + d
        }
    }
}

/// The relative error bound of f16 `pow(x, e)` by Vulkan's precision rules: `exp2(e log2 x)`
/// with log2 good to 2^-7 absolute for x in [0.5, 2] (3 ulp elsewhere), the exponent itself
/// rounded to f16, and exp2 good to `1 + 2|y|` ulp: the result lies within `x^e 2^(+-k)`,
/// times `1 +- (1 + 2|y|) u`. Returns `(2^-k (1 - ..), 2^k (1 + ..))`.
fn pow_factor(x: f64, e: f64, u: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let lg = x.log2().abs();
    let log_err = if (0.5..=2.0).contains(&x) {
        1.0 / 128.0
    } else {
        3.0 * u * lg
    };
    let k = e.abs() * (log_err + u * lg);
    let y = e.abs() * lg;
    let ulp = (1.0 + 2.0 * (y + k)) * u;
    ((-k).exp2() * (1.0 - ulp).max(0.0), k.exp2() * (1.0 + ulp))
}

/// The most one light's contribution moves under `q`, per channel (see the module comment).
#[allow(clippy::too_many_arguments)]
fn moved(
    light: &Light,
    m: &Material,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    model: SpecularModel,
    range: (DVec3, DVec3),
    q: &Perturb,
) -> DVec3 {
    let big = |x: DVec3| x.abs().max_element() > q.overflow;
    let inf = DVec3::splat(f64::INFINITY);
    let at = match crate::lighting::arrival(light, p) {
        crate::lighting::Arrival::Ambient(intensity) => {
            // k_a L_a: only the product's rounding (and overflow).
            let c = m.ka * intensity;
            if big(m.ka) || big(intensity) || big(c) {
                return inf;
            }
            let flushed = DVec3::select(c.cmplt(DVec3::splat(q.floor)), c, DVec3::ZERO);
            return c * q.rel_out + flushed;
        }
        crate::lighting::Arrival::Incident(at) => at,
    };
    if let Some(position) = at.position {
        if big(position) || big(position - p) {
            return inf;
        }
    }
    let (l, d, atten, color, cone) = (at.l, at.d, at.attenuation, at.color, at.cone);
    if big(color.ambient) || big(color.diffuse) || big(color.specular) {
        return inf;
    }
    // The chords by which l and v may turn: moving the point by dp turns the unit vector
    // towards a light at distance d by at most 2 dp / d (and never more than 2).
    let turn = |dp: f64, d: f64| {
        if dp <= 0.0 {
            0.0
        } else {
            (2.0 * dp / d).min(2.0)
        }
    };
    let dl = (turn(q.dp, d) + q.dl).min(2.0);
    let dv = (turn(q.dp_view, p.length()) + q.dv).min(2.0);
    // The falloff at the nearest and farthest distance (it decreases with d).
    let (mut s_lo, mut s_hi) = match atten {
        Some(a) => {
            let (near, far) = ((d - q.dp).max(0.0), d + q.dp);
            let (x, y) = (falloff(a, far), falloff(a, near));
            (
                x.min(y) * (1.0 - q.rel_att).max(0.0),
                x.max(y) * (1.0 + q.rel_att),
            )
        }
        None => (1.0, 1.0),
    };
    s_lo = s_lo.min(q.att_max);
    s_hi = s_hi.min(q.att_max * (1.0 + q.rel_att));
    if let Some((axis, cos_theta, e)) = cone {
        let c = axis.dot(-l);
        let dc = dl + q.dcos;
        let spot = |c: f64, hi: bool| {
            if c < cos_theta {
                0.0
            } else {
                q.pow_end(c, e, hi)
            }
        };
        s_lo *= spot(c - dc, false);
        s_hi *= spot(q.top(c, dc), true);
    }
    if s_lo < q.floor {
        s_lo = 0.0; // a falloff or spot factor below f16's normal range may flush
    }
    let nl = n.dot(l);
    let dnl = dl + q.dn;
    let (nl_lo, nl_hi) = ((nl - dnl).max(-1.0), (nl + dnl).min(1.0));
    let x = crate::lighting::specular_cosine(model, n, l, v, nl);
    // r = 2 (n.l) n - l is an isometry of l and turns by 2 theta with n; h = (l + v) / |l + v|
    // turns by at most 2 |d(l + v)| / |l + v|.
    let dx = match model {
        SpecularModel::Phong => dl + dv + 2.0 * q.dn,
        SpecularModel::Blinn => {
            let s = (l + v).length();
            let dh = if dl + dv == 0.0 {
                0.0
            } else {
                (2.0 * (dl + dv) / s).min(2.0)
            };
            q.dn + dh + q.dl
        }
    };
    let alpha = m.shininess;
    let spec = |x: f64, hi: bool| q.pow_end(x, alpha, hi);
    let x_top = q.top(x, dx);
    let spec_hi = if nl_hi > 0.0 { spec(x_top, true) } else { 0.0 };
    let spec_lo = if nl_lo > 0.0 {
        spec(x - dx, false)
    } else {
        0.0
    };
    let a = m.ka * color.ambient;
    let dd = m.kd * color.diffuse;
    let ss = m.ks * color.specular;
    let inner_hi = a + dd * nl_hi.max(0.0) + ss * spec_hi;
    let inner_lo = a + dd * nl_lo.max(0.0) + ss * spec_lo;
    if big(inner_hi) || big(inner_hi * s_hi) {
        return inf;
    }
    // Products below the floor may flush: each loses at most the floor times its other
    // factors (k_a L_a, k_d max(0, n.l), the pow result and k_s spec); and s I itself, where
    // it is below the floor, may become 0.
    let flush = q.floor * s_hi * (DVec3::ONE + color.diffuse + color.specular * (1.0 + m.ks));
    let c_hi = s_hi * inner_hi * (1.0 + q.rel_out) + flush;
    let c_lo = (s_lo * inner_lo * (1.0 - q.rel_out) - flush).max(DVec3::ZERO);
    let c_lo = DVec3::select(c_hi.cmplt(DVec3::splat(q.floor)), DVec3::ZERO, c_lo);
    // Measured from the exact interval (what `check` and `max_error` measure from): a
    // discontinuity the interval already spans costs nothing more.
    let (lo, hi) = range;
    let e = (c_hi - hi).max(lo - c_lo).max(DVec3::ZERO);
    // NaN (an infinite intensity times a zero factor) is no bound: infinite.
    DVec3::select(e.cmpge(DVec3::ZERO), e, inf)
}

/// The inputs' rounding at unit roundoff `u` (f32's or f64's): the view-space point, made by
/// the vertex transform (each coordinate a sum of products whose terms reach `scale`) and
/// interpolated, is off by up to `8 u scale`; the light's position, rounded from the host's
/// f64, and the difference `l - p` by `u` of their magnitudes each; the normal (transformed,
/// interpolated, normalized), `l`, `v` and each dot product by `8 u`; the falloff and the
/// products by `8 u` relative. Not capped at `x <= 1`: rounding can align a mirror exactly.
fn rounding_perturb(u: f64, p: DVec3, scale: f64, light_at: Option<DVec3>) -> Perturb {
    let point = 8.0 * u * scale.max(p.length());
    let dp = point + light_at.map_or(0.0, |lp| 2.0 * u * (lp.length() + (lp - p).length()));
    Perturb {
        dn: 8.0 * u,
        dp,
        dp_view: point,
        dl: 8.0 * u,
        dv: 8.0 * u,
        dcos: 8.0 * u,
        rel_att: 8.0 * u,
        rel_out: 8.0 * u,
        clamp_unit: false,
        att_max: f64::INFINITY,
        overflow: f64::INFINITY,
        ..Perturb::default()
    }
}

/// The magnitude the vertex transform's terms reach at vertex `x` (model space) under
/// `model_view`: per view coordinate `sum_j |M_ij x_j| + |M_i3|`, the largest. f32 rounds
/// the view-space point relative to this, not to `|p|` (a far camera: large terms that
/// cancel).
pub fn point_scale(model_view: &glam::DMat4, x: DVec3) -> f64 {
    let m = model_view;
    (0..3)
        .map(|i| {
            let r = m.row(i);
            (r.x * x.x).abs() + (r.y * x.y).abs() + (r.z * x.z).abs() + r.w.abs()
        })
        .fold(0.0, f64::max)
}

/// The perturbation of `normals = "oct<bits>"`.
fn oct(bits: u32) -> Perturb {
    Perturb {
        dn: oct_worst_angle(bits),
        clamp_unit: true,
        att_max: f64::INFINITY,
        overflow: f64::INFINITY,
        ..Perturb::default()
    }
}

/// The perturbation of `precision = "f16"` at a light `w` away from the point `p` (see
/// docs/accuracy.md for each constant: the operations of `shade_light` one by one).
fn f16_perturb(p: DVec3, light_at: Option<DVec3>) -> Perturb {
    let u = F16_U;
    // The point and the light rounded to f16, their difference rounded, and the length's
    // own roundings (normalize: a dot product, an inverse square root, a product).
    let dp = light_at.map_or(0.0, |lp| {
        let w = (lp - p).length();
        u * (lp.length() + p.length()) + 8.0 * u * w
    });
    Perturb {
        dn: 4.0 * u,
        dp,
        dp_view: 0.0,
        dl: 8.0 * u,
        dv: 8.0 * u,
        dcos: 4.0 * u,
        rel_att: 12.0 * u,
        rel_out: 10.0 * u,
        pow_u: Some(u),
        floor: F16_MIN_NORMAL,
        att_max: 1.0 / F16_MIN_NORMAL,
        clamp_unit: false,
        overflow: F16_MAX,
    }
}

/// The knob errors of one light at `(p, n)` whose exact contribution lies in `range` (its
/// interval: `(lo, hi)`), measured from that interval.
#[allow(clippy::too_many_arguments)]
pub fn light_errors(
    light: &Light,
    m: &Material,
    p: DVec3,
    n: DVec3,
    model: SpecularModel,
    range: (DVec3, DVec3),
    needs: &Needs,
) -> KnobErrors {
    let v = crate::math::normalize_or_zero(-p);
    let mut k = KnobErrors::default();
    if needs.oct16 {
        k.oct16 = moved(light, m, p, n, v, model, range, &oct(16));
    }
    if needs.oct8 {
        k.oct8 = moved(light, m, p, n, v, model, range, &oct(8));
    }
    if let Some(rays) = needs.depth {
        let dp = depth_displacement(p, rays);
        let q = Perturb {
            dp,
            dp_view: dp,
            clamp_unit: true,
            att_max: f64::INFINITY,
            overflow: f64::INFINITY,
            ..Perturb::default()
        };
        k.depth = moved(light, m, p, n, v, model, range, &q);
    }
    if needs.rounding {
        let at = light.position();
        let q32 = rounding_perturb(F32_U, p, needs.point_scale, at);
        k.rounding32 = moved(light, m, p, n, v, model, range, &q32);
        let q64 = rounding_perturb(f64::EPSILON / 2.0, p, needs.point_scale, at);
        k.rounding64 = moved(light, m, p, n, v, model, range, &q64);
    }
    if needs.f16 {
        let q = f16_perturb(p, light.position());
        if [m.ka, m.kd, m.ks].iter().any(|c| c.max_element() > F16_MAX)
            || p.abs().max_element() > F16_MAX
        {
            k.f16 = DVec3::splat(f64::INFINITY);
        } else {
            k.f16 = moved(light, m, p, n, v, model, range, &q);
        }
    }
    k
}

/// How far f32 arithmetic may move one light's contribution by rounding its own results
/// (`ulps` f32 ulps on each unit vector, dot product, falloff and product), with the
/// specular base not capped at 1: f32 can round `r.v` of a mirror seen head on to exactly 1
/// (or past it), where the f64 base is `1 - 1e-12` and `x^1e30` is 0 (issue 18's aligned
/// pixels). The conditioning test adds this range to its perturbed inputs'.
#[allow(clippy::too_many_arguments)]
pub fn f32_rounding_error(
    light: &Light,
    m: &Material,
    p: DVec3,
    n: DVec3,
    model: SpecularModel,
    value: DVec3,
    ulps: f64,
) -> DVec3 {
    let e = ulps * F32_U * 2.0;
    let q = Perturb {
        dn: e,
        dl: e,
        dv: e,
        dcos: e,
        rel_att: e,
        rel_out: e,
        clamp_unit: false,
        att_max: f64::INFINITY,
        overflow: f64::INFINITY,
        ..Perturb::default()
    };
    let v = crate::math::normalize_or_zero(-p);
    moved(light, m, p, n, v, model, (value, value), &q)
}

/// [`crate::lighting::shade_interval_of`] with the knob errors `needs` asks for.
pub fn shade_of<'a>(
    lights: impl IntoIterator<Item = &'a Light>,
    m: &Material,
    p: DVec3,
    n: DVec3,
    model: SpecularModel,
    eps: f64,
    needs: &Needs,
) -> Shaded {
    let mut out = Shaded::default();
    for light in lights {
        let mut c = light_interval(light, m, p, n, model, eps);
        if needs.any() {
            c.knob = light_errors(
                light,
                m,
                p,
                n,
                model,
                (c.lo.min(c.hi), c.lo.max(c.hi)),
                needs,
            );
        }
        out.add(&c);
    }
    out
}

/// What `hdr = "f16"` may do to a pixel of value `v` written in `batches` light batches
/// (each batch adds to the stored partial sum and stores it again): each store converts to
/// f16, which Vulkan lets round to nearest or toward zero, so up to one ulp (2^-10
/// relative, 2^-24 absolute among the subnormals; measured on lavapipe: 9.66e-4 relative,
/// so it truncates) of a partial sum no larger than the pixel's value; or saturates at
/// 65504 (handled by the comparison: a saturated channel matches any reference near or
/// above f16's maximum).
pub fn hdr_f16_error(v: DVec3, batches: u32) -> DVec3 {
    let k = batches.max(1) as f64;
    k * (v.abs() * 2.0 * F16_U + DVec3::splat(F16_MIN_NORMAL * 2.0 * F16_U))
}

/// What the reference must compute for a frame with these knobs, rendered `width x height`
/// through `projection` (`None` for knobs that move nothing the reference sees).
pub fn needs_for(
    knobs: &crate::settings::Knobs,
    projection: &glam::DMat4,
    width: u32,
    height: u32,
) -> Needs {
    use crate::settings::{Normals, Positions, Precision};
    // f64 lighting rebuilds each surface from its triangle: it reads neither the G-buffer's
    // normal nor its position.
    let gbuffer = knobs.precision != Precision::F64;
    Needs {
        oct16: gbuffer && knobs.normals == Normals::Oct16,
        oct8: gbuffer && knobs.normals == Normals::Oct8,
        depth: (gbuffer && knobs.positions == Positions::Depth).then(|| {
            ray_sum(
                crate::geometry::pixel_rays(projection, width, height),
                width,
                height,
            )
        }),
        f16: knobs.precision == Precision::F16,
        ..Needs::NONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Attenuation, LightColor};

    fn material(shininess: f64) -> Material {
        Material {
            name: "m".into(),
            ka: DVec3::splat(0.1),
            kd: DVec3::new(0.5, 0.6, 0.7),
            ks: DVec3::new(0.9, 0.8, 0.7),
            shininess,
        }
    }

    fn point(at: DVec3) -> Light {
        Light::Point {
            position: at,
            color: LightColor {
                ambient: DVec3::splat(0.2),
                diffuse: DVec3::ONE,
                specular: DVec3::ONE,
            },
            attenuation: Attenuation {
                a: 0.1,
                b: 0.2,
                c: 1.0,
                range: None,
            },
        }
    }

    /// A unit vector at angle `t` from `n` (in a seeded direction).
    fn tilt(n: DVec3, t: f64, rng: &mut crate::rng::SeededRng) -> DVec3 {
        let a = n.any_orthonormal_pair();
        let phi = std::f64::consts::TAU * rng.unit();
        let side = a.0 * phi.cos() + a.1 * phi.sin();
        (n * t.cos() + side * t.sin()).normalize()
    }

    /// The normal model bounds the change of every light's contribution when the normal
    /// turns by the format's worst angle, over seeded points, lights and both lobes; and a
    /// model with half the angle does not (so the test can fail).
    #[test]
    fn normal_errors_bound_turned_normals() {
        let mut rng = crate::rng::SeededRng::new(11);
        let mut worst = [0.0f64; 2];
        for model in [SpecularModel::Phong, SpecularModel::Blinn] {
            for shininess in [1.0, 10.0, 80.0, 1000.0] {
                let m = material(shininess);
                for _ in 0..400 {
                    let p = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, -2.0 - rng.unit());
                    let n = tilt(DVec3::Z, 1.4 * rng.unit(), &mut rng);
                    let light = point(DVec3::new(
                        4.0 * rng.unit() - 2.0,
                        4.0 * rng.unit() - 2.0,
                        -1.0 - 2.0 * rng.unit(),
                    ));
                    let exact = light_interval(&light, &m, p, n, model, 0.0).value;
                    for (bits, slot) in [(8, 0), (16, 1)] {
                        let t = oct_worst_angle(bits) - 1e-6;
                        let needs = Needs {
                            oct8: bits == 8,
                            oct16: bits == 16,
                            ..Needs::NONE
                        };
                        let k = light_errors(&light, &m, p, n, model, (exact, exact), &needs);
                        let bound = if bits == 8 { k.oct8 } else { k.oct16 };
                        for _ in 0..8 {
                            let n2 = tilt(n, t * rng.unit().sqrt(), &mut rng);
                            let moved = light_interval(&light, &m, p, n2, model, 0.0).value;
                            let e = (moved - exact).abs();
                            assert!(
                                e.cmple(bound * (1.0 + 1e-9) + DVec3::splat(1e-15)).all(),
                                "{model:?} alpha {shininess} oct{bits}: {e} > {bound}"
                            );
                            let ratio = (e / bound.max(DVec3::splat(1e-300))).max_element();
                            worst[slot] = worst[slot].max(ratio);
                        }
                    }
                }
            }
        }
        // The model is not vacuous: somewhere the turned normal uses most of it.
        assert!(
            worst[0] > 0.5 && worst[1] > 0.5,
            "largest share of the bound {worst:?}"
        );
    }

    /// Moving the point by the depth displacement stays within the depth model.
    #[test]
    fn depth_errors_bound_moved_points() {
        let mut rng = crate::rng::SeededRng::new(12);
        let m = material(40.0);
        for model in [SpecularModel::Phong, SpecularModel::Blinn] {
            for _ in 0..2000 {
                let p = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, -2.0 - rng.unit());
                let n = tilt(DVec3::Z, 1.4 * rng.unit(), &mut rng);
                let light = point(DVec3::new(rng.unit(), rng.unit(), -1.0 - rng.unit()));
                let exact = light_interval(&light, &m, p, n, model, 0.0).value;
                // A large ray sum, so the displacement is far above f64's rounding.
                let needs = Needs {
                    depth: Some(1e9),
                    ..Needs::NONE
                };
                let k = light_errors(&light, &m, p, n, model, (exact, exact), &needs);
                let dp = depth_displacement(p, 1e9);
                for _ in 0..4 {
                    let dir = tilt(DVec3::X, std::f64::consts::PI * rng.unit(), &mut rng);
                    let moved = light_interval(&light, &m, p + dir * dp, n, model, 0.0).value;
                    let e = (moved - exact).abs();
                    assert!(e.cmple(k.depth * (1.0 + 1e-6) + DVec3::splat(1e-15)).all());
                }
            }
        }
    }

    /// The rounding model bounds the contribution of a light whose inputs are rounded to f32
    /// (the point, the light's position and the normal, each rounded as the GPU receives
    /// them: a far camera makes the point's terms large) and moved by the model's own
    /// perturbation; near a light a few f32 ulps from the surface it is unbounded in effect
    /// (larger than the value), which is what f32 cannot reach.
    #[test]
    fn rounding_errors_bound_rounded_inputs() {
        let mut rng = crate::rng::SeededRng::new(13);
        let m = material(40.0);
        let r32 = |v: DVec3| v.as_vec3().as_dvec3();
        let mut worst = 0.0f64;
        for model in [SpecularModel::Phong, SpecularModel::Blinn] {
            for k in 0..3000 {
                // Every third point seen by a camera 1000 away (large terms, small p).
                let scale = if k % 3 == 0 { 1000.0 } else { 0.0 };
                let p = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, -2.0 - rng.unit());
                let n = tilt(DVec3::Z, 1.4 * rng.unit(), &mut rng);
                let at = DVec3::new(4.0 * rng.unit() - 2.0, 4.0 * rng.unit() - 2.0, -rng.unit());
                let light = point(at);
                let c = light_interval(&light, &m, p, n, model, 0.0);
                let needs = Needs {
                    rounding: true,
                    point_scale: scale,
                    ..Needs::NONE
                };
                let bound = light_errors(&light, &m, p, n, model, (c.lo, c.hi), &needs).rounding32;
                let u = F32_U;
                let dp = 8.0 * u * p.length().max(scale);
                for j in 0..4 {
                    // Rounded as the GPU gets them, then moved as far as the model allows.
                    let (p2, n2, at2) = if j == 0 {
                        (r32(p), r32(n).normalize(), r32(at))
                    } else {
                        let dir = tilt(DVec3::X, std::f64::consts::PI * rng.unit(), &mut rng);
                        (p + dir * dp, tilt(n, 8.0 * u * rng.unit(), &mut rng), at)
                    };
                    let moved = light_interval(&point(at2), &m, p2, n2, model, 0.0).value;
                    // Measured from the exact interval, as the ledger is.
                    let e = (c.lo - moved).max(moved - c.hi).max(DVec3::ZERO);
                    assert!(
                        e.cmple(bound * (1.0 + 1e-9) + DVec3::splat(1e-15)).all(),
                        "{model:?}: {e} > {bound} (j {j}, scale {scale})"
                    );
                    worst = worst.max((e / bound.max(DVec3::splat(1e-300))).max_element());
                }
            }
        }
        // Not vacuous: somewhere a perturbation uses a good part of the bound.
        assert!(worst > 0.1, "largest share of the bound {worst}");
        // A light 1e-5 above a point 1000 away: its rounding alone may move the value by
        // more than the value.
        let p = DVec3::new(0.0, 0.0, -1000.0);
        let light = point(p + DVec3::new(0.0, 1e-5, 0.0));
        let n = DVec3::Y;
        let c = light_interval(&light, &m, p, n, SpecularModel::Phong, 0.0);
        let needs = Needs {
            rounding: true,
            ..Needs::NONE
        };
        let k = light_errors(&light, &m, p, n, SpecularModel::Phong, (c.lo, c.hi), &needs);
        assert!(k.rounding32.max_element() > c.value.max_element(), "{k:?}");
        // f64 resolves it.
        assert!(
            k.rounding64.max_element() < 1e-6 * c.value.max_element(),
            "{k:?}"
        );
    }

    #[test]
    fn worst_angles_cover_the_measured_ones() {
        // gpu::encoding::tests measures 0.0037 and 0.94 degrees.
        assert!(oct_worst_angle(16).to_degrees() > 0.0037);
        assert!(oct_worst_angle(8).to_degrees() > 0.94);
        assert!(oct_worst_angle(8).to_degrees() < 0.97);
    }

    #[test]
    fn f16_beyond_its_range_is_unbounded() {
        let m = material(10.0);
        let mut light = point(DVec3::new(0.0, 0.0, -1.0));
        if let Light::Point { color, .. } = &mut light {
            color.diffuse = DVec3::splat(1e5);
        }
        let needs = Needs {
            f16: true,
            ..Needs::NONE
        };
        let p = DVec3::new(0.0, 0.0, -2.0);
        let value = light_interval(&light, &m, p, DVec3::Z, SpecularModel::Phong, 0.0).value;
        let k = light_errors(
            &light,
            &m,
            p,
            DVec3::Z,
            SpecularModel::Phong,
            (value, value),
            &needs,
        );
        assert!(k.f16.max_element().is_infinite());
    }
}
