//! The CPU reference: the whole frame rendered in f64 with the same pipeline as the GPU.
//!
//! Visibility is sampled at pixel centres by homogeneous rasterization: for the pixel's NDC
//! point `(x, y)` the perspective-correct barycentrics `b` of a triangle with clip-space
//! vertices `c_i` solve `sum b_i (c_i.x - x c_i.w) = 0`, `sum b_i (c_i.y - y c_i.w) = 0`,
//! `sum b_i = 1`, i.e. `b = A x E / sum(A x E)` with `A_i = c_i.x - x c_i.w` and
//! `E_i = c_i.y - y c_i.w`. The pixel is covered when every `b_i >= 0`, the point lies in front
//! (`sum b_i c_i.w > 0`) and its depth `sum b_i c_i.z / sum b_i c_i.w` is in [0, 1]: this clips
//! against the near and far planes without building clipped polygons. Depth test: strictly
//! greater (reversed-Z: the near plane has depth 1), objects and triangles in draw order, as on
//! the GPU.
//!
//! Interpolation: positions always perspective-correct (weights `b`); normals and vertex colours
//! use `b`, or the screen-linear weights `s_i = b_i w_i / sum(b_j w_j)` for
//! `interpolation = "linear"`.

use glam::{DVec2, DVec3, DVec4};
use rayon::prelude::*;

use crate::frame::Frame;
use crate::knob_error::Needs;
use crate::light_tree::{LightSum, Method};
use crate::lighting::Shaded;
use crate::math::normalize_or_zero;
use crate::scene::{Interpolation, ShadingModel};

/// What the reference saw at one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefPixel {
    /// Object id + 1 (0: background) and primitive id, as in the G-buffer's ids attachment.
    pub object: u32,
    pub primitive: u32,
    pub shaded: Shaded,
    /// The inputs `shaded` came from, for `check`'s conditioning test.
    pub surface: Surface,
    /// Other surfaces at this pixel whose depth is within the depth buffer's resolution of the
    /// visible one (`DEPTH_AMBIGUITY`): the device may show any of them. At most two kept.
    pub alternatives: [Option<Alternative>; 2],
}

/// A surface within the depth resolution of the visible one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alternative {
    pub object: u32,
    pub primitive: u32,
    pub shaded: Shaded,
    pub surface: Surface,
}

/// What a reference pixel's value was computed from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Surface {
    Background,
    /// Lit per fragment: view-space point and unit normal, material index.
    Fragment {
        p: DVec3,
        n: DVec3,
        material: usize,
    },
    /// Vertex-lit (flat, Gouraud): the colours of three vertices of `object`, mixed by
    /// `weights`.
    Vertices {
        object: usize,
        vertices: [usize; 3],
        weights: DVec3,
    },
}

/// The vertex stage saturates at f32's largest value before the colour is interpolated
/// (gbuffer.vert): so does the reference. A knob error of a saturated channel shrinks with
/// it: what was a relative error of the exact value (`e / lo`) is that of the saturated
/// one (`e / lo x max`); an unbounded one stays unbounded.
pub fn saturated(c: Shaded) -> Shaded {
    let max = f32::MAX as f64;
    let sat = |v: DVec3| v.min(DVec3::splat(max));
    let lo = c.lo.min(c.hi);
    let scale = DVec3::select(lo.cmpgt(DVec3::splat(max)), max / lo, DVec3::ONE);
    let shrink = |e: DVec3| DVec3::select(e.cmplt(DVec3::splat(f64::INFINITY)), e * scale, e);
    Shaded {
        value: sat(c.value),
        lo: sat(c.lo),
        hi: sat(c.hi),
        knob: c.knob.map(shrink),
        ..c
    }
}

/// The view-space shading point and unit normal of vertex `i` of `object`, as the reference
/// (and the vertex stage) lights it.
pub fn vertex_inputs(frame: &Frame, object: usize, i: usize) -> (DVec3, DVec3) {
    let o = &frame.objects[object];
    let v = &o.vertices[i];
    (
        o.model_view.transform_point3(v.shade_point),
        normalize_or_zero(o.normal_matrix * v.normal),
    )
}

/// Surfaces whose reversed-Z depths differ by less than this many f32 ulps of the depth are
/// indistinguishable to a D32_SFLOAT depth buffer (the f32 depth interpolation itself is off by
/// a few ulps): which one the device shows is ill-conditioned, not wrong.
pub const DEPTH_AMBIGUITY_ULPS: f64 = 16.0;

fn depth_tolerance(z: f64) -> f64 {
    DEPTH_AMBIGUITY_ULPS * z.abs().max(f32::MIN_POSITIVE as f64) * f32::EPSILON as f64
}

/// The reference image, row-major, top row first.
#[derive(Clone, Debug)]
pub struct ReferenceImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<RefPixel>,
    /// How its lights were summed, and what that certified: the largest half width of any
    /// pixel's (or vertex's) enclosure beyond the exact sum (0 for [`Method::Exact`]).
    pub method: Method,
    pub bound_max: f64,
    /// Light and node evaluations per shaded pixel (vertices of vertex-lit objects included).
    pub evaluations: u64,
    pub shaded: u64,
}

/// A triangle set up for rasterization.
struct Tri {
    object: usize,
    primitive: u32,
    clip: [DVec4; 3],
    /// For each edge (opposite vertex i): whether a pixel centre exactly on it belongs to this
    /// triangle (the top-left rule, as the device rasterizes).
    owns: [bool; 3],
    /// Pixel rows and columns it may cover (inclusive).
    rows: (u32, u32),
    cols: (u32, u32),
}

/// Per-vertex data in view space.
struct ViewObject {
    position: Vec<DVec3>,
    normal: Vec<DVec3>,
    /// Vertex-lit colour interval (flat, Gouraud).
    color: Vec<Shaded>,
    /// Per vertex, what the vertex transform's terms reach (`knob_error::point_scale`; only
    /// where the inputs' rounding is asked for).
    scale: Vec<f64>,
}

/// Render `frame` on the CPU. `eps` widens discontinuous lighting tests into intervals
/// (see [`Shaded`]); 0 gives the plain f64 value.
pub fn render_reference(frame: &Frame, eps: f64) -> ReferenceImage {
    render_reference_with_progress(frame, eps, &|_| {})
}

/// A light's evaluation count at a shading point, and its enclosure's half width.
fn cost(t: &crate::light_tree::TreeSum, lights: usize) -> (u64, f64) {
    let n = if t.nodes + t.lights > 0 {
        (t.nodes + t.lights) as u64
    } else {
        lights as u64
    };
    (n, t.bound.max_element())
}

/// [`render_reference`], calling `rows_done(1)` as each image row is finished (from rayon's
/// worker threads), for progress bars.
pub fn render_reference_with_progress(
    frame: &Frame,
    eps: f64,
    rows_done: &(dyn Fn(u64) + Sync),
) -> ReferenceImage {
    render_reference_sampled(frame, eps, None, Method::Exact, &Needs::NONE, rows_done)
}

/// [`render_reference_with_progress`] that shades only the pixels `sample` marks (row-major;
/// `None`: all), summing the lights by `method`. Visibility is still resolved everywhere
/// (cheap next to shading many lights); unshaded pixels keep the hit's ids with a NaN value
/// and no surface, and `check` skips them. Pixels lit per fragment also carry the knob errors
/// `needs` asks for (`Shaded::knob`).
pub fn render_reference_sampled(
    frame: &Frame,
    eps: f64,
    sample: Option<&[bool]>,
    method: Method,
    needs: &Needs,
    rows_done: &(dyn Fn(u64) + Sync),
) -> ReferenceImage {
    let (w, h) = (frame.width, frame.height);
    // Lights with a range are visited only where they reach (exactly the same sum); with the
    // tree, point lights without one through it.
    let sum = LightSum::new(&frame.lights, method);
    let mut work = Work::default();
    let views: Vec<ViewObject> = frame
        .objects
        .par_iter()
        .enumerate()
        .map(|(k, _)| view_object(frame, k, &sum, eps, needs))
        .collect::<Vec<_>>()
        .into_iter()
        .map(|(v, w)| {
            work.add(w);
            v
        })
        .collect();
    let tris = triangles(frame, &views);
    let background = crate::metrics::exact(frame.background);
    let mut pixels = vec![
        RefPixel {
            object: 0,
            primitive: 0,
            shaded: background,
            surface: Surface::Background,
            alternatives: [None, None],
        };
        (w * h) as usize
    ];
    let scene = Rasterized {
        frame,
        sum: &sum,
        views: &views,
        tris: &tris,
        eps,
        needs,
    };
    let rows = pixels
        .par_chunks_mut(w as usize)
        .enumerate()
        .map(|(y, row)| {
            let work = scene.row(y as u32, row, sample);
            rows_done(1);
            work
        })
        .collect::<Vec<_>>();
    for r in rows {
        work.add(r);
    }
    ReferenceImage {
        width: w,
        height: h,
        pixels,
        method,
        bound_max: work.bound,
        evaluations: work.evaluations,
        shaded: work.shaded,
    }
}

/// What shading cost and certified: light and node evaluations, the largest enclosure half
/// width, the points shaded.
#[derive(Clone, Copy, Default)]
struct Work {
    evaluations: u64,
    bound: f64,
    shaded: u64,
}

impl Work {
    fn add(&mut self, o: Work) {
        self.evaluations += o.evaluations;
        self.bound = self.bound.max(o.bound);
        self.shaded += o.shaded;
    }
}

/// Object `k`'s vertices in view space, and, for a vertex-lit object, their colours (the
/// vertex stage's lighting).
fn view_object(
    frame: &Frame,
    k: usize,
    sum: &LightSum,
    eps: f64,
    needs: &Needs,
) -> (ViewObject, Work) {
    let o = &frame.objects[k];
    let position: Vec<DVec3> = o
        .vertices
        .iter()
        .map(|v| o.model_view.transform_point3(v.position))
        .collect();
    let normal: Vec<DVec3> = o
        .vertices
        .iter()
        .map(|v| normalize_or_zero(o.normal_matrix * v.normal))
        .collect();
    let scale: Vec<f64> = if needs.rounding {
        o.vertices
            .iter()
            .map(|v| crate::knob_error::point_scale(&o.model_view, v.position))
            .collect()
    } else {
        Vec::new()
    };
    let mut work = Work::default();
    let color = if o.shading == ShadingModel::Phong {
        Vec::new()
    } else {
        let m = &frame.materials[o.material];
        work.shaded = o.vertices.len() as u64;
        (0..o.vertices.len())
            .map(|i| {
                let (p, n) = vertex_inputs(frame, k, i);
                // Of the knob models only the inputs' rounding acts on the vertex stage's
                // own lighting.
                let vertex_needs = Needs {
                    rounding: needs.rounding,
                    point_scale: scale.get(i).copied().unwrap_or(0.0),
                    ..Needs::NONE
                };
                let t = sum.shade_with(m, p, n, frame.specular, eps, &vertex_needs);
                let (e, b) = cost(&t, frame.lights.len());
                work.evaluations += e;
                work.bound = work.bound.max(b);
                saturated(t.shaded)
            })
            .collect()
    };
    let view = ViewObject {
        position,
        normal,
        color,
        scale,
    };
    (view, work)
}

/// Every triangle set up for rasterization, in draw order, with the pixel rows and columns it
/// may cover (all of them where a vertex lies behind the eye).
fn triangles(frame: &Frame, views: &[ViewObject]) -> Vec<Tri> {
    let (w, h) = (frame.width, frame.height);
    let mut tris = Vec::new();
    for (k, (o, v)) in frame.objects.iter().zip(views).enumerate() {
        for (t, idx) in o.triangles.iter().enumerate() {
            let clip = idx.map(|i| frame.projection * v.position[i as usize].extend(1.0));
            let mut owns = [true; 3];
            let (rows, cols) = if clip.iter().all(|c| c.w > 0.0) {
                let s = clip.map(|c| ndc_to_pixel(DVec2::new(c.x / c.w, c.y / c.w), w, h));
                owns = top_left_edges(&s);
                let lo = s[0].min(s[1]).min(s[2]);
                let hi = s[0].max(s[1]).max(s[2]);
                // Pixel centres at i + 0.5 inside [lo, hi].
                let first = |a: f64| (a - 0.5).ceil().max(0.0);
                let last = |b: f64, n: u32| (b - 0.5).floor().min(n as f64 - 1.0);
                let (c0, c1) = (first(lo.x), last(hi.x, w));
                let (r0, r1) = (first(lo.y), last(hi.y, h));
                if c0 > c1 || r0 > r1 {
                    continue;
                }
                ((r0 as u32, r1 as u32), (c0 as u32, c1 as u32))
            } else {
                ((0, h - 1), (0, w - 1))
            };
            tris.push(Tri {
                object: k,
                primitive: t as u32,
                clip,
                owns,
                rows,
                cols,
            });
        }
    }
    tris
}

/// What rasterizing and shading a row reads.
struct Rasterized<'a> {
    frame: &'a Frame,
    sum: &'a LightSum<'a>,
    views: &'a [ViewObject],
    tris: &'a [Tri],
    eps: f64,
    needs: &'a Needs,
}

impl Rasterized<'_> {
    /// Row `y`: the depth test over every triangle, then the visible surface (and up to two
    /// within the depth resolution of it) shaded where `sample` wants the pixel.
    fn row(&self, y: u32, row: &mut [RefPixel], sample: Option<&[bool]>) -> Work {
        let (w, h) = (self.frame.width, self.frame.height);
        let mut work = Work::default();
        // Reversed-Z, as on the GPU: cleared to 0, nearer is larger.
        let mut depth = vec![0.0f64; w as usize];
        let mut hit: Vec<Option<(usize, DVec3)>> = vec![None; w as usize];
        // Hits within the depth resolution of the best one so far (see DEPTH_AMBIGUITY_ULPS).
        let mut near: Vec<Vec<(usize, DVec3, f64)>> = vec![Vec::new(); w as usize];
        for (ti, t) in self.tris.iter().enumerate() {
            if y < t.rows.0 || y > t.rows.1 {
                continue;
            }
            for x in t.cols.0..=t.cols.1 {
                let ndc = pixel_to_ndc(x, y, w, h);
                let Some((b, z)) = cover(&t.clip, &t.owns, ndc) else {
                    continue;
                };
                let xi = x as usize;
                if z > depth[xi] {
                    if let Some((pt, pb)) = hit[xi] {
                        near[xi].push((pt, pb, depth[xi]));
                    }
                    depth[xi] = z;
                    hit[xi] = Some((ti, b));
                } else if hit[xi].is_some() && depth[xi] - z <= depth_tolerance(z) {
                    near[xi].push((ti, b, z));
                }
            }
        }
        let shade = |ti: usize, b: DVec3| {
            shade_pixel(
                self.frame,
                self.sum,
                self.views,
                &self.tris[ti],
                b,
                self.eps,
                self.needs,
            )
        };
        for (x, px) in row.iter_mut().enumerate() {
            let wanted = sample.is_none_or(|s| s[y as usize * w as usize + x]);
            if let (Some((ti, _)), false) = (hit[x], wanted) {
                let t = &self.tris[ti];
                px.object = t.object as u32 + 1;
                px.primitive = t.primitive;
                px.shaded = crate::metrics::exact(DVec3::NAN);
                continue;
            }
            let Some((ti, b)) = hit[x] else { continue };
            let (shaded, e, bd) = shade(ti, b);
            *px = shaded;
            work.evaluations += e;
            work.bound = work.bound.max(bd);
            work.shaded += (e > 0) as u64;
            let tol = depth_tolerance(depth[x]);
            let mut k = 0;
            for &(at, ab, az) in &near[x] {
                if k < 2 && depth[x] - az <= tol && at != ti {
                    let (alt, e, bd) = shade(at, ab);
                    work.evaluations += e;
                    work.bound = work.bound.max(bd);
                    px.alternatives[k] = Some(Alternative {
                        object: alt.object,
                        primitive: alt.primitive,
                        shaded: alt.shaded,
                        surface: alt.surface,
                    });
                    k += 1;
                }
            }
        }
        work
    }
}

fn ndc_to_pixel(ndc: DVec2, w: u32, h: u32) -> DVec2 {
    DVec2::new(
        (ndc.x + 1.0) * 0.5 * w as f64,
        (ndc.y + 1.0) * 0.5 * h as f64,
    )
}

fn pixel_to_ndc(x: u32, y: u32, w: u32, h: u32) -> DVec2 {
    DVec2::new(
        (x as f64 + 0.5) / w as f64 * 2.0 - 1.0,
        (y as f64 + 0.5) / h as f64 * 2.0 - 1.0,
    )
}

/// Barycentrics this close to 0 put the pixel centre on the edge (f64 rounding of an exact
/// tie is around 1e-16).
const ON_EDGE: f64 = 1e-12;

/// The top-left rule (Vulkan's and D3D's tie rule, with y pointing down): a pixel centre
/// exactly on an edge shared by two triangles belongs to the one for which that edge is a
/// *top* edge (horizontal, the triangle below it) or a *left* edge (the triangle to its
/// right). Edge i is the one opposite vertex i; `s` are screen positions in pixels.
fn top_left_edges(s: &[DVec2; 3]) -> [bool; 3] {
    let mut owns = [false; 3];
    for (i, own) in owns.iter_mut().enumerate() {
        let (a, b, v) = (s[(i + 1) % 3], s[(i + 2) % 3], s[i]);
        let d = b - a;
        *own = if d.y == 0.0 {
            v.y > a.y
        } else {
            v.x > a.x + (v.y - a.y) * d.x / d.y
        };
    }
    owns
}

/// Perspective-correct barycentrics and depth of the pixel ray's hit, if it covers `clip`.
/// A centre on an edge counts only where the triangle `owns` that edge.
fn cover(clip: &[DVec4; 3], owns: &[bool; 3], ndc: DVec2) -> Option<(DVec3, f64)> {
    let a = DVec3::new(
        clip[0].x - ndc.x * clip[0].w,
        clip[1].x - ndc.x * clip[1].w,
        clip[2].x - ndc.x * clip[2].w,
    );
    let e = DVec3::new(
        clip[0].y - ndc.y * clip[0].w,
        clip[1].y - ndc.y * clip[1].w,
        clip[2].y - ndc.y * clip[2].w,
    );
    let c = a.cross(e);
    let sum = c.x + c.y + c.z;
    if sum == 0.0 || !sum.is_finite() {
        return None; // degenerate, or seen edge-on
    }
    let mut b = c / sum;
    for (k, own) in owns.iter().enumerate() {
        if b[k] < -ON_EDGE || (b[k].abs() <= ON_EDGE && !own) {
            return None;
        }
        b[k] = b[k].max(0.0);
    }
    let wsum = b.x * clip[0].w + b.y * clip[1].w + b.z * clip[2].w;
    if wsum <= 0.0 {
        return None;
    }
    let z = (b.x * clip[0].z + b.y * clip[1].z + b.z * clip[2].z) / wsum;
    if !(0.0..=1.0).contains(&z) {
        return None;
    }
    Some((b, z))
}

/// The pixel, and (for a pixel lit per fragment) its evaluations and enclosure half width.
fn shade_pixel(
    frame: &Frame,
    sum: &LightSum<'_>,
    views: &[ViewObject],
    t: &Tri,
    b: DVec3,
    eps: f64,
    needs: &Needs,
) -> (RefPixel, u64, f64) {
    let mut cost_of = (0, 0.0);
    let o = &frame.objects[t.object];
    let v = &views[t.object];
    let idx = o.triangles[t.primitive as usize].map(|i| i as usize);
    let weights = match frame.interpolation {
        Interpolation::Perspective => b,
        Interpolation::Linear => {
            // Perspective-correct weights are b_i = (s_i / w_i) / sum(s_j / w_j), so the
            // screen-space ones are s_i = b_i w_i / sum(b_j w_j).
            let q = DVec3::new(b.x * t.clip[0].w, b.y * t.clip[1].w, b.z * t.clip[2].w);
            q / (q.x + q.y + q.z)
        }
    };
    let mix = |f: &dyn Fn(usize) -> DVec3, wt: DVec3| {
        wt.x * f(idx[0]) + wt.y * f(idx[1]) + wt.z * f(idx[2])
    };
    let (shaded, surface) = match o.shading {
        ShadingModel::Phong => {
            let p = mix(&|i| v.position[i], b);
            let n = normalize_or_zero(mix(&|i| v.normal[i], weights));
            let m = &frame.materials[o.material];
            let scale = idx
                .iter()
                .filter_map(|&i| v.scale.get(i))
                .fold(0.0f64, |a, &b| a.max(b));
            let t = sum.shade_with(m, p, n, frame.specular, eps, &needs.at_scale(scale));
            cost_of = cost(&t, frame.lights.len());
            let material = o.material;
            (t.shaded, Surface::Fragment { p, n, material })
        }
        ShadingModel::Flat | ShadingModel::Gouraud => (
            Shaded {
                value: mix(&|i| v.color[i].value, weights),
                lo: mix(&|i| v.color[i].lo, weights),
                hi: mix(&|i| v.color[i].hi, weights),
                pow_err: mix(&|i| v.color[i].pow_err, weights),
                spec_alpha: mix(&|i| v.color[i].spec_alpha, weights),
                // The lossy knobs act on what the lighting pass reads; vertex colours are
                // lit in the vertex stage, in f32, from the vertex data: only the inputs'
                // rounding moves them.
                knob: crate::lighting::KnobErrors {
                    rounding32: mix(&|i| v.color[i].knob.rounding32, weights),
                    rounding64: mix(&|i| v.color[i].knob.rounding64, weights),
                    ..Default::default()
                },
                vertex_max: idx
                    .iter()
                    .map(|&i| {
                        let c = &v.color[i];
                        c.value.abs().max(c.lo.abs()).max(c.hi.abs())
                    })
                    .fold(DVec3::ZERO, DVec3::max),
            },
            Surface::Vertices {
                object: t.object,
                vertices: idx,
                weights,
            },
        ),
    };
    let px = RefPixel {
        object: t.object as u32 + 1,
        primitive: t.primitive,
        shaded,
        surface,
        alternatives: [None, None],
    };
    (px, cost_of.0, cost_of.1)
}
