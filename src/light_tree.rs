//! The hierarchical f64 reference: a light's contribution summed through a tree of its point
//! lights, each node either opened or replaced by a certified enclosure of its exact sum, so
//! that `check` of a million lights without a range shades a full image in minutes instead of
//! hours (docs/many-lights.md, "Reference").
//!
//! This is lightcuts (Walter et al. 2005) with a certified total instead of an estimated one:
//! a shading point starts from the roots, and while the summed enclosure widths exceed
//! `rel * lower + abs` (per channel, `lower` a certified lower bound of the point's value), the
//! widest node is opened. A node is replaced only where every light in it is a point light
//! without a range sharing one attenuation, the point lies outside its box, and the box is
//! entirely in front of the point's tangent plane (then `max(0, n . l)` never clamps) or
//! entirely behind it (then only its ambient part is left), both with the margin `eps` of the
//! reference's discontinuous tests. The enclosure of each term:
//!
//! - diffuse: the group's second-order multipole expansion about its centroid (the moments of
//!   [`crate::far_field::Moments`]) with the Taylor remainder of [`crate::far_field::group_remainder`] at
//!   the point itself (`delta = 0`), plus f64 rounding;
//! - ambient: `[att(rho1), att(rho0)]` over the box's farthest and nearest distances (the
//!   falloff is decreasing);
//! - specular: the lobe's base (`r . v` or `n . h`) over the cone of directions to the box, by
//!   the chord `|l - l0| <= 2 sin(beta / 2)`, raised to the shininess, times the falloff's
//!   range.
//!
//! The tree is this module's own (a binary k-d tree, leaves of up to [`LEAF`] lights), not the
//! GPU's (`gpu::tree`): a reference must not share the code it checks.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::{DMat3, DVec3};

use crate::far_field::{group_remainder_with, kernel, kernel_magnitudes, Moments};
use crate::knob_error::{shade_of, Needs, F16_MAX, F16_U};
use crate::light_grid::LightGrid;
use crate::lighting::{pow_rel_error, KnobErrors, Shaded, ATTENUATION_FLOOR};
use crate::math::normalize_or_zero;
use crate::scene::{Light, Material, SpecularModel};

/// `max |D^2 (x / |x|) [s, s]|` over unit `x`, `s`: the vector `((3 c^2 - 1) x - 2 c s)`,
/// `c = x . s`, has squared length `1 + 2 c^2 - 3 c^4`, largest (4/3) at `c^2 = 1/3`.
const D2_UNIT: f64 = 1.154_700_538_379_251_5;

/// Multiplies the two Taylor remainders (1 in the library; the tests shrink it to show that
/// a bound too small is caught).
#[cfg(not(test))]
fn remainder_scale() -> f64 {
    1.0
}
#[cfg(test)]
thread_local! {
    static REMAINDER_SCALE: std::cell::Cell<f64> = const { std::cell::Cell::new(1.0) };
}
#[cfg(test)]
fn remainder_scale() -> f64 {
    REMAINDER_SCALE.with(|s| s.get())
}

/// Most lights in a leaf (summed exactly when it is opened).
pub const LEAF: usize = 32;

/// How much a shading point may err: per channel at most `rel * lower + abs`, `lower` a
/// certified lower bound of its exact value.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Budget {
    pub rel: f64,
    pub abs: f64,
}

/// How the reference sums the lights at a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Every light, in f64 (lights with a range only where they reach: the same sum).
    Exact,
    /// Point lights without a range through the [`ReferenceTree`], within the budget.
    Tree(Budget),
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Tree(_) => "tree",
        }
    }
}

/// The lights of a frame as the reference sums them: the grid's exact sum of every light
/// the tree does not hold, plus the tree's enclosure of the rest.
pub struct LightSum<'a> {
    lights: &'a [Light],
    grid: LightGrid<'a>,
    tree: Option<(ReferenceTree, Budget)>,
}

impl<'a> LightSum<'a> {
    pub fn new(lights: &'a [Light], method: Method) -> LightSum<'a> {
        let tree = match method {
            Method::Exact => None,
            Method::Tree(b) => ReferenceTree::build(lights).map(|t| (t, b)),
        };
        let grid = match tree {
            Some(_) => LightGrid::except(lights, in_tree),
            None => LightGrid::new(lights),
        };
        LightSum { lights, grid, tree }
    }

    /// The sum at `(p, n)`: an enclosure of the exact [`crate::lighting::shade_interval`].
    pub fn shade(
        &self,
        m: &Material,
        p: DVec3,
        n: DVec3,
        model: SpecularModel,
        eps: f64,
    ) -> TreeSum {
        self.shade_with(m, p, n, model, eps, &Needs::NONE)
    }

    /// [`Self::shade`] that also computes the knob errors `needs` asks for (see
    /// [`crate::knob_error`]).
    pub fn shade_with(
        &self,
        m: &Material,
        p: DVec3,
        n: DVec3,
        model: SpecularModel,
        eps: f64,
        needs: &Needs,
    ) -> TreeSum {
        let rest = self.grid.shade_with(m, p, n, model, eps, needs);
        match &self.tree {
            None => TreeSum {
                shaded: rest,
                ..TreeSum::default()
            },
            Some((t, b)) => t.shade(self.lights, m, p, n, model, eps, *b, &rest, needs),
        }
    }
}

/// What the tree needs of a node whose lights can be enclosed together.
#[derive(Clone, Debug)]
struct Group {
    /// The shared attenuation `(a, b, c)`.
    att: (f64, f64, f64),
    /// Summed intensities.
    ambient: DVec3,
    specular: DVec3,
    /// Per channel of the diffuse and of the specular intensity: the moments about `centre`.
    centre: DVec3,
    moments: [Moments; 3],
    spec_moments: [Moments; 3],
}

#[derive(Clone, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// The node's lights are `order[first..first + count]`.
    first: u32,
    count: u32,
    /// Two children, or none (a leaf).
    children: Option<[u32; 2]>,
    /// `None`: mixed attenuations (or a range): never replaced, always opened.
    group: Option<Group>,
}

/// A k-d tree over the point lights without a range of a scene (indices into its light list).
#[derive(Clone, Debug)]
pub struct ReferenceTree {
    nodes: Vec<Node>,
    order: Vec<u32>,
    /// From view space into the tree's frame: the principal axes of the light positions, so
    /// that a layer of lights tilted in view space (a floor seen from above) gets thin boxes.
    rot: DMat3,
}

/// Whether the tree holds `l`: a point light without a range at a finite position.
pub fn in_tree(l: &Light) -> bool {
    matches!(l, Light::Point { position, attenuation, .. }
        if attenuation.range.is_none() && position.is_finite())
}

/// One shading point summed through the tree: the enclosure, the half width of its
/// approximated part per channel, and what it cost.
#[derive(Clone, Copy, Debug, Default)]
pub struct TreeSum {
    /// `value` the estimate; `[lo, hi]` encloses the exact value (with the eps intervals of
    /// the lights summed exactly).
    pub shaded: Shaded,
    /// The largest distance from `value` to the exact sum the approximation allows.
    pub bound: DVec3,
    /// Node enclosures computed (kept or opened later), and lights summed one by one.
    pub nodes: u32,
    pub lights: u32,
}

impl ReferenceTree {
    /// The tree over `lights`' members that [`in_tree`] accepts (`None` if there are none).
    pub fn build(lights: &[Light]) -> Option<ReferenceTree> {
        let mut order: Vec<u32> = (0..lights.len() as u32)
            .filter(|&i| in_tree(&lights[i as usize]))
            .collect();
        if order.is_empty() {
            return None;
        }
        let at = |i: u32| lights[i as usize].position().unwrap_or(DVec3::ZERO);
        let rot = principal_axes(order.iter().map(|&i| at(i)));
        let pos: Vec<DVec3> = (0..lights.len() as u32).map(|i| rot * at(i)).collect();
        let mut nodes = Vec::with_capacity(2 * order.len() / LEAF + 2);
        let n = order.len();
        build_node(lights, &pos, &mut order, 0, n, &mut nodes);
        Some(ReferenceTree { nodes, order, rot })
    }

    /// How many lights it holds, and nodes it has.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The tree's lights at `(p, n)` (view space, unit normal) with material `m`, refined
    /// until the enclosure fits `budget` (or every light is summed), added to `rest` (the sum
    /// of the other lights).
    #[allow(clippy::too_many_arguments)]
    pub fn shade(
        &self,
        lights: &[Light],
        m: &Material,
        p: DVec3,
        n: DVec3,
        model: SpecularModel,
        eps: f64,
        budget: Budget,
        rest: &Shaded,
        needs: &Needs,
    ) -> TreeSum {
        // The enclosures work in the tree's frame (a rotation: dot products are unchanged);
        // the leaves' exact sums in view space.
        let view = At {
            m,
            p,
            n,
            v: normalize_or_zero(-p),
            model,
            eps,
            needs: *needs,
        };
        let at = At {
            p: self.rot * p,
            n: self.rot * n,
            v: self.rot * view.v,
            ..view
        };
        // The lights summed elsewhere count towards the lower bound the budget scales with.
        let mut exact = *rest;
        let mut out = TreeSum::default();
        // The cut: replaced nodes, widest first.
        // The cut: replaced nodes (their enclosures in `held`), widest first in `cut`.
        let mut held: Vec<Enclosure> = Vec::new();
        let mut live: Vec<bool> = Vec::new();
        let mut cut: BinaryHeap<Entry> = BinaryHeap::new();
        let mut open: Vec<u32> = vec![0];
        // Running sums over the cut of the widths and of `value - bound`; checked against a
        // fresh sum before stopping, so subtraction's drift cannot end the refinement early
        // (and at least every `held.len() / 2` steps: amortized O(1) per enclosure).
        let (mut width, mut lower) = (DVec3::ZERO, DVec3::ZERO);
        let mut since = 0usize;
        let fresh = |held: &[Enclosure], live: &[bool]| {
            let (mut w, mut l) = (DVec3::ZERO, DVec3::ZERO);
            for (e, _) in held.iter().zip(live).filter(|(_, &k)| k) {
                w += e.bound;
                l += e.value - e.bound;
            }
            (w, l)
        };
        let fits = |width: DVec3, lower: DVec3| {
            let allowed = budget.rel * lower.max(DVec3::ZERO) + DVec3::splat(budget.abs);
            width.cmple(allowed).all()
        };
        // An enclosure wider than a few times its value (close to the box) is opened at
        // once: it would only be opened later.
        let useful =
            |e: &Enclosure| e.bound.max_element() <= 4.0 * e.value.abs().max_element() + budget.abs;
        loop {
            while let Some(k) = open.pop() {
                let node = &self.nodes[k as usize];
                if let Some(e) = self.enclose(node, &at).filter(useful) {
                    width += e.bound;
                    lower += e.value - e.bound;
                    cut.push(Entry {
                        key: e.bound.element_sum(),
                        node: k,
                        slot: held.len() as u32,
                    });
                    held.push(e);
                    live.push(true);
                } else if let Some(c) = node.children {
                    open.extend(c);
                } else {
                    self.sum_leaf(node, lights, &view, &mut exact);
                    out.lights += node.count;
                }
            }
            since += 1;
            if fits(width, exact.lo + lower) || since > held.len() / 2 + 16 {
                since = 0;
                (width, lower) = fresh(&held, &live);
                if fits(width, exact.lo + lower) {
                    break;
                }
            }
            // Open the widest: its children (or its lights) replace it.
            let Some(top) = cut.pop() else { break };
            let e = &held[top.slot as usize];
            width -= e.bound;
            lower -= e.value - e.bound;
            live[top.slot as usize] = false;
            let node = &self.nodes[top.node as usize];
            match node.children {
                Some(c) => open.extend(c),
                None => {
                    self.sum_leaf(node, lights, &view, &mut exact);
                    out.lights += node.count;
                }
            }
        }
        out.shaded = exact;
        for (e, _) in held.iter().zip(&live).filter(|(_, &k)| k) {
            out.shaded.value += e.value;
            out.shaded.lo += e.lo;
            out.shaded.hi += e.hi;
            out.shaded.pow_err += e.pow_err;
            out.shaded.spec_alpha += e.spec_alpha;
            out.shaded.knob.add(&e.knob);
            out.bound += e.bound;
        }
        out.nodes = held.len() as u32;
        out
    }

    /// Adds the exact sum of a leaf's lights to `acc` (`at` in view space).
    fn sum_leaf(&self, node: &Node, lights: &[Light], at: &At, acc: &mut Shaded) {
        let ids = &self.order[node.first as usize..][..node.count as usize];
        let near = ids.iter().map(|&i| &lights[i as usize]);
        let s = shade_of(near, at.m, at.p, at.n, at.model, at.eps, &at.needs);
        acc.add(&s);
    }

    /// The enclosure of `node`'s exact sum at `(p, n)`, or `None` where it must be opened.
    ///
    /// By where the box lies against the tangent plane (`n . (y - p)` between `nmin` and
    /// `nmax`), with `margin = eps rho1` (a light within it has `|n . l| <= eps`, where the
    /// exact reference's interval holds both decisions of the GPU):
    /// - behind: only ambient; where it may hold such lights, `hi` extends by what they can
    ///   add in front;
    /// - in front: the expansion (natural value within `bound`); where it may hold such
    ///   lights, `lo` extends by what they can add (an eps interval, as the exact
    ///   reference's, not an approximation: it does not count against the budget);
    /// - straddling: `[0, largest]` for diffuse and specular, all of it in `bound`.
    fn enclose(&self, node: &Node, at: &At) -> Option<Enclosure> {
        let At { m, p, n, eps, .. } = *at;
        let g = node.group.as_ref()?;
        let (a, b, c) = g.att;
        let gap = (node.lo - p).max(p - node.hi).max(DVec3::ZERO);
        let rho0 = gap.length();
        let rho1 = (p - node.lo).abs().max((p - node.hi).abs()).length();
        // Outside the box, and where the falloff's floor does not act (the kernel is exact).
        let floor_acts = (a * rho0 + b) * rho0 + c < ATTENUATION_FLOOR;
        if rho0.is_nan() || rho0 <= 0.0 || !rho1.is_finite() || floor_acts {
            return None;
        }
        let att = |d: f64| 1.0 / ((a * d + b) * d + c);
        let (att_near, att_far) = (att(rho0), att(rho1));
        let centre = 0.5 * (node.lo + node.hi);
        let half = 0.5 * (node.hi - node.lo);
        // n . (y - p) over the box.
        let nc = n.dot(centre - p);
        let spread = n.abs().dot(half);
        let (nmin, nmax) = (nc - spread, nc + spread);
        let margin = eps * rho1;
        let w_d: DVec3 = DVec3::new(g.moments[0].w, g.moments[1].w, g.moments[2].w);

        // Ambient: att between its values at the nearest and farthest distance.
        let amb_lo = m.ka * g.ambient * att_far;
        let amb_hi = m.ka * g.ambient * att_near;
        let mut e = Enclosure {
            value: 0.5 * (amb_lo + amb_hi),
            lo: amb_lo,
            hi: amb_hi,
            bound: 0.5 * (amb_hi - amb_lo),
            pow_err: DVec3::ZERO,
            spec_alpha: DVec3::ZERO,
            knob: group_knob_errors(m, g, w_d, att_near, &at.needs),
        };
        if nmax < -margin {
            return Some(e); // entirely behind: no diffuse or specular term
        }
        let spec = self.specular(node, g, at, att_near, att_far);
        // The most a light of the node adds in front with |n . l| <= eps.
        let grazing = m.kd * w_d * att_near * eps + spec.map_or(DVec3::ZERO, |s| s.hi);
        if nmax <= 0.0 {
            // Behind or on the plane: 0, or up to `grazing` where the GPU may see it in front.
            e.hi += grazing;
            return Some(e);
        }
        if nmin <= 0.0 {
            // Straddling: max(0, n . l) <= nmax / rho0.
            let most =
                m.kd * w_d * att_near * (nmax / rho0).max(eps) + spec.map_or(DVec3::ZERO, |s| s.hi);
            if !most.is_finite() {
                return None;
            }
            e.value += 0.5 * most;
            e.hi += most;
            e.bound += 0.5 * most;
            return Some(e);
        }
        // In front: the multipole expansion at the point, per channel.
        let r0 = g.centre - p;
        let ne = n.dot(centre - g.centre).abs() + spread;
        let nr = nmax;
        let mags = kernel_magnitudes(rho0, a, b, c);
        let ker = kernel(r0.length(), a, b, c);
        for ch in 0..3 {
            let mo = &g.moments[ch];
            if mo.w == 0.0 || m.kd[ch] == 0.0 {
                continue;
            }
            let f = n_dot_group_field_with(ker, r0, n, mo);
            let rem = group_remainder_with(mags, rho1, ne, 0.0, nr, mo) * remainder_scale();
            // f64 rounding of terms no larger than W att(rho0) each, a few dozen of them.
            let round = 1e-13 * mo.w * att_near;
            let (val, err) = (m.kd[ch] * f, m.kd[ch] * (rem + round));
            e.value[ch] += val;
            e.lo[ch] += val - err;
            e.hi[ch] += val + err;
            e.bound[ch] += err;
        }
        if let Some(sp) = spec {
            // Two enclosures of the same sum: keep their intersection.
            let (mut s_lo, mut s_hi) = (sp.lo, sp.hi);
            let second = self.specular_expansion(g, at, (rho0, rho1), &sp);
            if let Some((val, err)) = second {
                let (lo2, hi2) = (s_lo.max(val - err), s_hi.min(val + err));
                if lo2.cmple(hi2).all() {
                    (s_lo, s_hi) = (lo2, hi2);
                }
            }
            let s = 0.5 * (s_lo + s_hi);
            e.value += s;
            e.lo += s_lo;
            e.hi += s_hi;
            e.bound += 0.5 * (s_hi - s_lo);
            e.pow_err = s * pow_rel_error(m.shininess);
            e.spec_alpha = s * m.shininess;
        }
        if nmin <= margin {
            e.lo -= grazing;
        }
        (e.value.is_finite() && e.lo.is_finite() && e.hi.is_finite()).then_some(e)
    }

    /// The range of the node's specular sum for lights in front: the lobe's base (`r . v`
    /// or `n . h`) over the cone of directions to the box, by the chord
    /// `|l - l0| <= 2 sin(beta / 2)`, raised to the shininess, times the falloff's range.
    /// `None` without a specular term.
    fn specular(
        &self,
        node: &Node,
        g: &Group,
        at: &At,
        att_near: f64,
        att_far: f64,
    ) -> Option<SpecRange> {
        let At {
            m,
            p,
            n,
            v,
            model,
            eps,
            ..
        } = *at;
        if !(m.ks.max_element() > 0.0 && g.specular.max_element() > 0.0) {
            return None;
        }
        let centre = 0.5 * (node.lo + node.hi);
        let (dc, radius) = ((centre - p).length(), (0.5 * (node.hi - node.lo)).length());
        // |l + v| over the box, from below (Blinn-Phong's half vector; 0: unknown).
        let mut a_min = 0.0;
        let (b_lo, b_hi) = if dc > radius {
            let l0 = (centre - p) / dc;
            let sin_b = radius / dc;
            let chord = (2.0 - 2.0 * (1.0 - sin_b * sin_b).max(0.0).sqrt())
                .max(0.0)
                .sqrt();
            let (base, reach) = match model {
                // r . v = l . u with u the reflection of v: |l . u - l0 . u| <= |l - l0|.
                SpecularModel::Phong => ((2.0 * n.dot(v) * n - v).dot(l0), chord),
                // With a = l + v, b = l0 + v: |a^ - b^|^2 = (|a - b|^2 - (|a| - |b|)^2) /
                // (|a| |b|) <= chord^2 / (|b| (|b| - chord)), as |a| >= |b| - chord.
                SpecularModel::Blinn => {
                    let hv = l0 + v;
                    let len = hv.length();
                    if len > chord {
                        a_min = len - chord;
                        (n.dot(hv / len), chord / (len * (len - chord)).sqrt())
                    } else {
                        (0.0, 2.0)
                    }
                }
            };
            ((base - reach).max(-1.0), (base + reach).min(1.0))
        } else {
            (-1.0, 1.0)
        };
        let alpha = m.shininess;
        let (lobe_lo, lobe_hi) = if alpha == 0.0 {
            // max(0, x)^0: 1 where the base is positive (ambiguous within eps).
            if b_lo > eps {
                (1.0, 1.0)
            } else if b_hi < -eps {
                (0.0, 0.0)
            } else {
                (0.0, 1.0)
            }
        } else {
            (b_lo.max(0.0).powf(alpha), b_hi.max(0.0).powf(alpha))
        };
        Some(SpecRange {
            lo: m.ks * g.specular * (att_far * lobe_lo),
            hi: m.ks * g.specular * (att_near * lobe_hi),
            b_lo,
            b_hi,
            a_min,
        })
    }

    /// The node's specular sum to first order about its centre, with the second-order
    /// remainder `1/2 sum w |s|^2 max ||Hessian of g||` over the box, `g(y) = att(|y - p|)
    /// t(l)^alpha` (`t = u . l` for Phong, `n . h` for Blinn-Phong): per channel the
    /// estimate and its error. `None` where the lobe's base may reach 0 over the box (the
    /// clamp is not smooth) or `|l + v|` may.
    ///
    /// Bounds of the factors over the box (`rho` in `[rho0, rho1]`): with `q = a rho^2 + b
    /// rho + c`, `|A'| = q' / q^2`, `|A''| <= (2 q'^2 + 2 a q) / q^3`, `||Hess A|| <=
    /// max(|A''|, |A'| / rho)`; the map `x -> x / |x|` has first derivative of norm `1 / |x|`
    /// and, along one direction `s`, second derivative of norm at most `D2_UNIT |s|^2 / |x|^2`
    /// (only the diagonal `[s, s]` enters Taylor's remainder), so with `sin = sqrt(1 - t^2)`
    /// `|grad t| <= sin / rho` (Phong), `sin / (|a| rho)` (Blinn, `a = l + v`) and
    /// `|Hess t [s, s]| <= D2_UNIT / rho^2`, `D2_UNIT (1 / |a|^2 + sin / |a|) / rho^2`; then
    /// `f = t^alpha` and `g = A f` by the product and chain rules.
    fn specular_expansion(
        &self,
        g: &Group,
        at: &At,
        (rho0, rho1): (f64, f64),
        sp: &SpecRange,
    ) -> Option<(DVec3, DVec3)> {
        let At {
            m, p, n, v, model, ..
        } = *at;
        let alpha = m.shininess;
        let unit_a = sp.a_min.is_nan() || sp.a_min <= 0.0;
        if sp.b_lo.is_nan() || sp.b_lo <= 0.0 || (model == SpecularModel::Blinn && unit_a) {
            return None;
        }
        let (a, b, c) = g.att;
        let q = |d: f64| (a * d + b) * d + c;
        let dq = |d: f64| 2.0 * a * d + b;
        // At the centre, exactly.
        let r = g.centre - p;
        let rho = r.length();
        let l = r / rho;
        let att = 1.0 / q(rho);
        let datt = -dq(rho) / (q(rho) * q(rho));
        let project = |x: DVec3, y: DVec3| y - x.dot(y) * x;
        let (t, grad_t) = match model {
            SpecularModel::Phong => {
                let u = 2.0 * n.dot(v) * n - v;
                (u.dot(l), project(l, u) / rho)
            }
            SpecularModel::Blinn => {
                let av = l + v;
                let la = av.length();
                let h = av / la;
                (n.dot(h), project(l, project(h, n)) / (la * rho))
            }
        };
        if t.is_nan() || t <= 0.0 {
            return None;
        }
        let f = t.powf(alpha);
        let grad_f = alpha * (f / t) * grad_t; // t > 0
        let grad_g = datt * f * l + att * grad_f;
        // Over the box.
        let (q0, q1) = (q(rho0), q(rho1));
        let a_max = 1.0 / q0;
        let a1_max = dq(rho1) / (q0 * q0);
        let a2_max = (2.0 * dq(rho1).powi(2) + 2.0 * a * q1) / q0.powi(3);
        let ha = a2_max.max(a1_max / rho0);
        // t^e over the box for e = alpha - k, from the lobe's ends (b^alpha known).
        let (hi_a, lo_a) = (sp.b_hi.powf(alpha), sp.b_lo.powf(alpha));
        let power = |k: i32| {
            if alpha - k as f64 >= 0.0 {
                hi_a / sp.b_hi.powi(k)
            } else {
                lo_a / sp.b_lo.powi(k)
            }
        };
        // |grad t| = |P_l u| / rho or |P_l P_h n| / (|a| rho), P the projection off a unit
        // vector, and |P_l u| = sqrt(1 - t^2) (Phong), |P_h n| = sqrt(1 - t^2) (Blinn).
        let sin_max = (1.0 - sp.b_lo * sp.b_lo).max(0.0).sqrt();
        let (gt, ht) = match model {
            SpecularModel::Phong => (sin_max / rho0, D2_UNIT / (rho0 * rho0)),
            SpecularModel::Blinn => {
                let am = sp.a_min;
                (
                    sin_max / (am * rho0),
                    D2_UNIT * (1.0 / (am * am) + sin_max / am) / (rho0 * rho0),
                )
            }
        };
        let f_max = hi_a;
        let (gf, hf) = if alpha == 0.0 {
            (0.0, 0.0)
        } else {
            (
                alpha * power(1) * gt,
                alpha * (alpha - 1.0).abs() * power(2) * gt * gt + alpha * power(1) * ht,
            )
        };
        let hess = ha * f_max + 2.0 * a1_max * gf + a_max * hf;
        let (mut val, mut err) = (DVec3::ZERO, DVec3::ZERO);
        for ch in 0..3 {
            let mo = &g.spec_moments[ch];
            val[ch] = m.ks[ch] * (mo.w * att * f + grad_g.dot(mo.s1));
            err[ch] = m.ks[ch]
                * (0.5 * mo.abs[1] * hess * remainder_scale() + 1e-13 * mo.w * a_max * f_max);
        }
        (val.is_finite() && err.is_finite()).then_some((val, err))
    }
}

/// `n . sum_i w_i F(r0 + s_i)` to second order in the offsets `s_i` (the moments `mo` about
/// the group's centre, `r0` from the point to it): `W n.F + n.J S1 + 1/2 n.H : M2` with
/// `J = h I + g1 r r^T` and `H_ajk = g1 (d_aj r_k + d_ak r_j + d_jk r_a) + g2 r_a r_j r_k`
/// (far_field.rs's `group_terms` contracted with `n`, in closed form).
pub fn n_dot_group_field(r0: DVec3, n: DVec3, mo: &Moments, att: (f64, f64, f64)) -> f64 {
    n_dot_group_field_with(kernel(r0.length(), att.0, att.1, att.2), r0, n, mo)
}

/// [`n_dot_group_field`] with `kernel(|r0|, ..)` given (`k`), for several channels at once.
pub fn n_dot_group_field_with(k: (f64, f64, f64), r0: DVec3, n: DVec3, mo: &Moments) -> f64 {
    let (h, g1, g2) = k;
    let nr = n.dot(r0);
    let [xx, yy, zz, xy, xz, yz] = mo.m2;
    let m2 = |u: DVec3| {
        DVec3::new(
            xx * u.x + xy * u.y + xz * u.z,
            xy * u.x + yy * u.y + yz * u.z,
            xz * u.x + yz * u.y + zz * u.z,
        )
    };
    let trace = xx + yy + zz;
    let first = h * n.dot(mo.s1) + g1 * nr * r0.dot(mo.s1);
    let second = g1 * (2.0 * n.dot(m2(r0)) + nr * trace) + g2 * nr * r0.dot(m2(r0));
    mo.w * h * nr + first + 0.5 * second
}

/// A shading point: material, position, unit normal and view direction, specular model, and
/// the eps band of the reference's discontinuous tests.
#[derive(Clone, Copy)]
struct At<'a> {
    m: &'a Material,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    model: SpecularModel,
    eps: f64,
    needs: Needs,
}

/// The range of a node's specular sum for lights in front, and of the lobe's base over it.
#[derive(Clone, Copy, Debug)]
struct SpecRange {
    lo: DVec3,
    hi: DVec3,
    b_lo: f64,
    b_hi: f64,
    a_min: f64,
}

/// A replaced node: its estimate, the interval `[lo, hi]` holding the exact sum's (with its
/// eps intervals), the largest distance `bound` of the natural exact value from the estimate
/// (what the budget limits), and its share of the pixel's own error terms (see [`Shaded`]).
#[derive(Clone, Copy, Debug)]
struct Enclosure {
    value: DVec3,
    lo: DVec3,
    hi: DVec3,
    bound: DVec3,
    pow_err: DVec3,
    spec_alpha: DVec3,
    knob: KnobErrors,
}

/// A node of the cut in the heap: its enclosure's summed width, the node, and where its
/// enclosure is held.
struct Entry {
    key: f64,
    node: u32,
    slot: u32,
}

impl PartialEq for Entry {
    fn eq(&self, o: &Entry) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Entry) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Entry) -> Ordering {
        self.key.total_cmp(&o.key)
    }
}

/// A replaced node's knob errors: at most the most its lights can give under any normal
/// and position (both the exact and the perturbed sum lie in `[0, most]`), `most` with
/// every specular base at 1; for f16, with the base up to `1 + 40 u` and Vulkan's pow
/// error, and infinite where a summed intensity is beyond f16's range. Crude, but only far
/// nodes are replaced, whose sums are small.
fn group_knob_errors(
    m: &Material,
    g: &Group,
    w_d: DVec3,
    att_near: f64,
    needs: &Needs,
) -> KnobErrors {
    if !needs.any() {
        return KnobErrors::default();
    }
    let most = att_near * (m.ka * g.ambient + m.kd * w_d + m.ks * g.specular);
    let mut k = KnobErrors::default();
    if needs.oct16 {
        k.oct16 = most;
    }
    if needs.oct8 {
        k.oct8 = most;
    }
    if needs.depth.is_some() {
        k.depth = most;
    }
    if needs.rounding {
        (k.rounding32, k.rounding64) = (most, most);
    }
    if needs.f16 {
        let beyond = [g.ambient, w_d, g.specular]
            .iter()
            .any(|c| c.max_element() > F16_MAX);
        let spec = crate::lighting::pow_pos(1.0 + 40.0 * F16_U, m.shininess)
            * 2f64.powf(m.shininess / 64.0);
        let top = att_near * (m.ka * g.ambient + m.kd * w_d + m.ks * g.specular * spec);
        k.f16 = if beyond {
            DVec3::splat(f64::INFINITY)
        } else {
            top * (1.0 + 64.0 * F16_U)
        };
    }
    k
}

/// Builds the node over `order[first..first + count]` (positions `pos`, in the tree's
/// frame), its subtree after it; returns its index.
fn build_node(
    lights: &[Light],
    pos: &[DVec3],
    order: &mut [u32],
    first: usize,
    count: usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let ids = &order[first..first + count];
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &i in ids {
        lo = lo.min(pos[i as usize]);
        hi = hi.max(pos[i as usize]);
    }
    let k = nodes.len() as u32;
    nodes.push(Node {
        lo,
        hi,
        first: first as u32,
        count: count as u32,
        children: None,
        group: group_of(lights, pos, ids),
    });
    if count > LEAF {
        // Split at the median of the box's longest axis.
        let axis = (hi - lo).max_position();
        let mid = count / 2;
        order[first..first + count].select_nth_unstable_by(mid, |&x, &y| {
            pos[x as usize][axis].total_cmp(&pos[y as usize][axis])
        });
        let left = build_node(lights, pos, order, first, mid, nodes);
        let right = build_node(lights, pos, order, first + mid, count - mid, nodes);
        nodes[k as usize].children = Some([left, right]);
    }
    k
}

/// The group data of `ids`, if they share one attenuation (all are point lights without a
/// range: [`in_tree`]).
fn group_of(lights: &[Light], pos: &[DVec3], ids: &[u32]) -> Option<Group> {
    let mut att = None;
    let (mut ambient, mut diffuse, mut specular) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let (mut weighted, mut plain) = (DVec3::ZERO, DVec3::ZERO);
    for &i in ids {
        let Light::Point {
            color,
            attenuation: at,
            ..
        } = &lights[i as usize]
        else {
            return None;
        };
        let key = (at.a, at.b, at.c);
        if *att.get_or_insert(key) != key {
            return None;
        }
        ambient += color.ambient;
        diffuse += color.diffuse;
        specular += color.specular;
        weighted += color.diffuse.element_sum() * pos[i as usize];
        plain += pos[i as usize];
    }
    let total = diffuse.element_sum();
    let centre = if total > 0.0 {
        weighted / total
    } else {
        plain / ids.len() as f64
    };
    // The six moment sets (diffuse and specular, per channel) in one pass.
    let mut moments = [Moments::default(); 3];
    let mut spec_moments = [Moments::default(); 3];
    for &i in ids {
        let Light::Point { color, .. } = &lights[i as usize] else {
            continue;
        };
        let s = pos[i as usize] - centre;
        for ch in 0..3 {
            moments[ch].add(s, color.diffuse[ch]);
            spec_moments[ch].add(s, color.specular[ch]);
        }
    }
    Some(Group {
        att: att?,
        ambient,
        specular,
        centre,
        moments,
        spec_moments,
    })
}

/// The principal axes of `points` (rows of the returned rotation, largest spread first; the
/// identity for fewer than two points): cyclic Jacobi on their covariance.
fn principal_axes(points: impl Iterator<Item = DVec3> + Clone) -> DMat3 {
    let (mut n, mut mean) = (0.0, DVec3::ZERO);
    for p in points.clone() {
        n += 1.0;
        mean += p;
    }
    if n < 2.0 {
        return DMat3::IDENTITY;
    }
    mean /= n;
    let mut a = [[0.0f64; 3]; 3];
    for p in points {
        let d = p - mean;
        let d = [d.x, d.y, d.z];
        for (r, row) in a.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v += d[r] * d[c] / n;
            }
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off.is_nan() || off <= 1e-30 * diag {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            // Rotate in the (p, q) plane so that a[p][q] becomes 0.
            let theta = 0.5 * (2.0 * a[p][q]).atan2(a[q][q] - a[p][p]);
            let (sn, cs) = theta.sin_cos();
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = cs * akp - sn * akq;
                row[q] = sn * akp + cs * akq;
            }
            let (ap, aq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| cs * ap[k] - sn * aq[k]);
            a[q] = std::array::from_fn(|k| sn * ap[k] + cs * aq[k]);
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = cs * vp - sn * vq;
                row[q] = sn * vp + cs * vq;
            }
        }
    }
    // Columns of v are the eigenvectors; order them by eigenvalue.
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&x, &y| a[y][y].total_cmp(&a[x][x]));
    let axis = |k: usize| DVec3::new(v[0][k], v[1][k], v[2][k]).normalize();
    let (e0, e1) = (axis(idx[0]), axis(idx[1]));
    let e1 = (e1 - e0.dot(e1) * e0).normalize();
    let e2 = e0.cross(e1);
    if !(e0.is_finite() && e1.is_finite() && e2.is_finite()) {
        return DMat3::IDENTITY;
    }
    DMat3::from_cols(e0, e1, e2).transpose()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::far_field::group_terms;
    use crate::lighting::shade_interval;
    use crate::rng::SeededRng;
    use crate::scene::{Attenuation, LightColor};

    fn cloud(rng: &mut SeededRng, count: usize, ambient: f64) -> Vec<Light> {
        (0..count)
            .map(|_| Light::Point {
                position: rng.in_box(DVec3::new(-20.0, 0.2, -20.0), DVec3::new(20.0, 2.0, 20.0)),
                color: LightColor {
                    ambient: DVec3::splat(ambient * rng.unit()),
                    diffuse: DVec3::new(0.02, 0.05, 0.08) * (0.5 + rng.unit()),
                    specular: DVec3::splat(0.03 * rng.unit()),
                },
                attenuation: Attenuation {
                    a: 1.0,
                    b: 0.0,
                    c: 1.0,
                    range: None,
                },
            })
            .collect()
    }

    fn material(shininess: f64) -> Material {
        Material {
            name: "m".into(),
            ka: DVec3::splat(0.1),
            kd: DVec3::new(0.6, 0.5, 0.4),
            ks: DVec3::splat(0.3),
            shininess,
        }
    }

    #[test]
    fn the_closed_form_is_the_group_expansion() {
        let mut rng = SeededRng::new(11);
        for k in 0..200 {
            let centre = rng.in_box(DVec3::splat(-1.0), DVec3::ONE);
            let pts: Vec<(DVec3, f64)> = (0..12)
                .map(|_| {
                    (
                        centre + rng.in_box(DVec3::splat(-0.4), DVec3::splat(0.4)),
                        rng.unit(),
                    )
                })
                .collect();
            let mo = Moments::of(centre, pts.iter().copied());
            let p = rng.in_box(DVec3::splat(-8.0), DVec3::splat(8.0));
            let n = rng.in_box(DVec3::splat(-1.0), DVec3::ONE).normalize();
            let att = [(1.0, 0.0, 0.0), (1.0, 0.0, 1.0), (0.2, 0.5, 0.3)][k % 3];
            let t = group_terms(centre - p, &mo, att.0, att.1, att.2);
            let want = n.x * t[0] + n.y * t[1] + n.z * t[2];
            let got = n_dot_group_field(centre - p, n, &mo, att);
            assert!(
                (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                "{got} {want}"
            );
        }
    }

    /// Stats of the tree against the exact sum over random points and normals above and
    /// below clouds of lights (with and without light ambient), Phong and Blinn-Phong,
    /// shininess 1 to 200, the end-to-end check's eps and none.
    struct Stats {
        /// Cases where the exact interval was not inside the tree's, or the value error
        /// exceeded the bound, or the bound the budget.
        outside: usize,
        over_budget: usize,
        /// Largest measured error / bound, and bound / budget.
        worst: f64,
        used: f64,
        evaluations_per_point: f64,
        lights: usize,
    }

    fn against_exact(budget: Budget, cases: usize) -> Stats {
        let mut rng = SeededRng::new(5);
        let mut st = Stats {
            outside: 0,
            over_budget: 0,
            worst: 0.0,
            used: 0.0,
            evaluations_per_point: 0.0,
            lights: 20_000,
        };
        let mut evaluated = 0u64;
        for ambient in [0.0, 0.01] {
            let lights = cloud(&mut rng, st.lights, ambient);
            let tree = ReferenceTree::build(&lights).unwrap();
            assert_eq!(tree.len(), lights.len());
            for k in 0..cases {
                let eps = [2e-3, 0.0][k % 2];
                let p = rng.in_box(DVec3::new(-15.0, -1.0, -15.0), DVec3::new(15.0, 0.0, 15.0));
                let n = if k % 4 == 0 {
                    rng.in_box(DVec3::splat(-1.0), DVec3::ONE).normalize()
                } else {
                    DVec3::Y
                };
                let model = [SpecularModel::Phong, SpecularModel::Blinn][(k / 2) % 2];
                let m = material([1.0, 16.0, 200.0][k % 3]);
                let exact = shade_interval(&lights, &m, p, n, model, eps);
                let t = tree.shade(
                    &lights,
                    &m,
                    p,
                    n,
                    model,
                    eps,
                    budget,
                    &Shaded::default(),
                    &Needs::NONE,
                );
                evaluated += t.nodes as u64 + t.lights as u64;
                for c in 0..3 {
                    let err = (t.shaded.value[c] - exact.value[c]).abs();
                    let tiny = 1e-14 * exact.value[c];
                    let inside = t.shaded.lo[c] <= exact.lo[c] + tiny
                        && exact.hi[c] <= t.shaded.hi[c] + tiny
                        && err <= t.bound[c] * (1.0 + 1e-9) + tiny;
                    st.outside += !inside as usize;
                    let allowed = budget.rel * exact.value[c] + budget.abs;
                    st.over_budget += (t.bound[c] > allowed * (1.0 + 1e-9)) as usize;
                    if t.bound[c] > 0.0 {
                        st.worst = st.worst.max(err / t.bound[c]);
                    }
                    st.used = st.used.max(t.bound[c] / allowed);
                }
            }
        }
        st.evaluations_per_point = evaluated as f64 / (2 * cases) as f64;
        st
    }

    /// The enclosure holds the exact sum within the budget, with far fewer evaluations than
    /// lights, and its width is honest (the measured error reaches a fair share of it).
    #[test]
    fn the_enclosure_holds_the_exact_sum_within_the_budget() {
        let budget = Budget {
            rel: 1e-3,
            abs: 1e-9,
        };
        let st = against_exact(budget, 80);
        println!(
            "worst error / bound {:.3}, bound / budget up to {:.3}, {:.0} evaluations per point",
            st.worst, st.used, st.evaluations_per_point
        );
        assert_eq!(st.outside, 0, "exact value outside the enclosure");
        assert_eq!(st.over_budget, 0, "bound beyond the budget");
        assert!(st.evaluations_per_point < st.lights as f64 / 2.0);
        assert!(st.used > 0.25, "the budget was hardly used: {}", st.used);
        // not a bound so loose it could hide anything
        assert!(st.worst > 0.01, "error / bound at most {}", st.worst);
    }

    /// One node against its lights' exact sum, for diffuse-only and specular-only materials
    /// (Phong and Blinn-Phong): over random clusters and points in front of them, the largest
    /// measured error / bound of the enclosure, and how often the exact sum lay outside it.
    fn node_ratio(specular: bool, cases: usize) -> (f64, usize) {
        let mut rng = SeededRng::new(17);
        let (mut worst, mut outside) = (0.0f64, 0);
        for k in 0..cases {
            let count = 8 + (rng.unit() * 60.0) as usize;
            let size = 0.2 + rng.unit();
            let centre = DVec3::new(0.0, 2.5 + 8.0 * rng.unit(), 0.0);
            let lights: Vec<Light> = (0..count)
                .map(|_| Light::Point {
                    position: centre + rng.in_box(DVec3::splat(-size), DVec3::splat(size)),
                    color: LightColor {
                        ambient: DVec3::ZERO,
                        diffuse: DVec3::splat(0.5 + rng.unit()),
                        specular: DVec3::splat(0.5 + rng.unit()),
                    },
                    attenuation: Attenuation {
                        a: [1.0, 0.3][k % 2],
                        b: [0.0, 0.5][k % 2],
                        c: 1.0,
                        range: None,
                    },
                })
                .collect();
            let mut m = material([2.0, 16.0, 60.0][k % 3]);
            if specular {
                m.ka = DVec3::ZERO;
                m.kd = DVec3::ZERO;
            } else {
                m.ks = DVec3::ZERO;
            }
            let model = [SpecularModel::Phong, SpecularModel::Blinn][(k / 3) % 2];
            // a point under the cluster, a normal towards it; for the lobe, a view direction
            // near the mirror one so that it is lit
            let p = DVec3::new(4.0 * rng.unit() - 2.0, 0.0, 4.0 * rng.unit() - 2.0);
            let n = (DVec3::Y + 0.3 * rng.in_box(DVec3::splat(-1.0), DVec3::ONE)).normalize();
            let l0 = (centre - p).normalize();
            let mirror = 2.0 * n.dot(l0) * n - l0;
            let v = (mirror + 0.3 * rng.in_box(DVec3::splat(-1.0), DVec3::ONE)).normalize();
            // the reference's frame: the eye at p + v (so that normalize(-p) is v)
            let (p, lights) = (
                -v,
                lights
                    .into_iter()
                    .map(|mut l| {
                        if let Some(q) = l.position_mut() {
                            *q -= p + v;
                        }
                        l
                    })
                    .collect::<Vec<_>>(),
            );
            let tree2 = ReferenceTree::build(&lights).unwrap();
            let root = &tree2.nodes[0];
            // only boxes wholly in front (the expansions; a straddling box is [0, largest])
            let (rp, rn) = (tree2.rot * p, tree2.rot * n);
            let (c0, h0) = (0.5 * (root.lo + root.hi), 0.5 * (root.hi - root.lo));
            if rn.dot(c0 - rp) - rn.abs().dot(h0) <= 0.0 {
                continue;
            }
            let at = At {
                m: &m,
                p: rp,
                n: rn,
                v: tree2.rot * normalize_or_zero(-p),
                model,
                eps: 0.0,
                needs: Needs::NONE,
            };
            let Some(e) = tree2.enclose(root, &at) else {
                continue;
            };
            let exact = shade_interval(&lights, &m, p, n, model, 0.0).value;
            for c in 0..3 {
                let err = (e.value[c] - exact[c]).abs();
                if e.bound[c] > 0.0 {
                    worst = worst.max(err / e.bound[c]);
                }
                outside += (exact[c] < e.lo[c] - 1e-12 * exact[c]
                    || exact[c] > e.hi[c] + 1e-12 * exact[c]) as usize;
            }
        }
        (worst, outside)
    }

    /// A node's enclosure holds its lights' sum, and a remainder shrunk below what the
    /// measured error reaches lets the exact sum out (the sabotage that shows the test can
    /// fail). At a point the remainders are loose: the diffuse one is reached to about 1.5%
    /// (the `sum w |s|^3` moments add the third-order terms without their cancellation),
    /// the specular one to a few percent; 1/128 and 1/32 of them are caught.
    #[test]
    fn a_node_encloses_its_lights_and_a_shrunk_remainder_does_not() {
        for (specular, shrink) in [(false, 1.0 / 128.0), (true, 1.0 / 32.0)] {
            let (worst, outside) = node_ratio(specular, 400);
            println!("specular {specular}: worst error / bound {worst:.3}");
            assert_eq!(outside, 0, "the exact sum outside the enclosure");
            assert!(worst > 0.005, "error / bound at most {worst}");
            REMAINDER_SCALE.with(|s| s.set(shrink));
            let (_, outside) = node_ratio(specular, 400);
            REMAINDER_SCALE.with(|s| s.set(1.0));
            assert!(
                outside > 0,
                "a remainder {shrink} of its size went unnoticed"
            );
        }
    }

    #[test]
    fn the_tree_frame_is_the_principal_axes() {
        // a thin tilted slab: its normal is the axis of least spread (the third row)
        let mut rng = SeededRng::new(2);
        let normal = DVec3::new(0.3, 0.9, -0.3).normalize();
        let (e1, e2) = normal.any_orthonormal_pair();
        let pts: Vec<DVec3> = (0..2000)
            .map(|_| {
                let (u, w, h) = (rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5);
                20.0 * u * e1 + 8.0 * w * e2 + 0.3 * h * normal
            })
            .collect();
        let r = principal_axes(pts.iter().copied());
        assert!((r * normal).z.abs() > 0.9999, "{:?}", r * normal);
        assert!((r * e1).x.abs() > 0.999);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r * r.transpose()).abs_diff_eq(DMat3::IDENTITY, 1e-12));
        assert_eq!(principal_axes(std::iter::once(DVec3::ONE)), DMat3::IDENTITY);
    }

    #[test]
    fn other_lights_and_mixed_attenuations_are_left_to_the_exact_sum() {
        let mut rng = SeededRng::new(9);
        let mut lights = cloud(&mut rng, 100, 0.0);
        if let Light::Point { attenuation, .. } = &mut lights[3] {
            attenuation.a = 2.0;
        }
        if let Light::Point { attenuation, .. } = &mut lights[4] {
            attenuation.range = Some(3.0);
        }
        lights.push(Light::Ambient {
            intensity: DVec3::ONE,
        });
        let tree = ReferenceTree::build(&lights).unwrap();
        assert_eq!(tree.len(), 100 - 1);
        // the root mixes two attenuations: it is never replaced
        assert!(tree.nodes[0].group.is_none());
        let m = material(16.0);
        let (p, n) = (DVec3::new(0.0, -1.0, 0.0), DVec3::Y);
        let none = Budget { rel: 0.0, abs: 0.0 };
        let t = tree.shade(
            &lights,
            &m,
            p,
            n,
            SpecularModel::Blinn,
            0.0,
            none,
            &Shaded::default(),
            &Needs::NONE,
        );
        // with no budget every light is summed exactly
        assert_eq!(t.bound, DVec3::ZERO);
        assert_eq!(t.lights, 99);
    }
}
