//! `check`: the GPU image held against the f64 CPU reference, two ways.
//!
//! - End to end: the reference renders the scene itself (visibility, interpolation, lighting)
//!   and is compared with the GPU image. Pixels where the two disagree on which triangle is
//!   visible (object id or primitive id differ: silhouettes and shared edges that lie within
//!   rounding of a pixel centre) are left out and counted; too many of them fail the check.
//! - Shading only: the reference lighting is applied to the GPU's own read-back G-buffer
//!   (position, normal, material) for every per-fragment-lit pixel, which isolates the
//!   lighting pass from rasterization differences.

use serde_json::json;

use crate::conditioning::Classifier;
use crate::error::Result;
use crate::frame::Frame;
use crate::knob_error::{hdr_f16_error, Needs};
use crate::light_tree::{in_tree, Budget, LightSum, Method};
use crate::metrics::{exact, within, ErrorStats, Ledger, Slack, Tolerance};
use crate::reference::{render_reference_sampled, RefPixel, ReferenceImage};
use crate::renderer::{render_frame, GBuffer, RenderOptions, RenderOutput};
use crate::scene::Scene;
use crate::settings::MaxError;
use crate::vk::Context;

/// The tolerances a check applies, derived from the frame (docs/accuracy.md, "How `check` measures error").
#[derive(Clone, Copy, Debug)]
pub struct CheckSettings {
    pub end_to_end: Tolerance,
    pub shading_only: Tolerance,
    /// Half-width of the ambiguity band of discontinuous tests, end to end.
    pub eps_end_to_end: f64,
    /// The same for shading only (inputs are identical, only f32 arithmetic differs).
    pub eps_shading: f64,
    /// Most pixels that may be excluded, as a fraction of all pixels.
    pub max_excluded_fraction: f64,
    /// How far the conditioning test moves each input, in f32 ulps, end to end (vertex
    /// transforms and interpolation round several times) and shading only (the G-buffer holds
    /// the exact inputs; uploads and the lighting arithmetic round).
    pub ulps_end_to_end: f64,
    pub ulps_shading: f64,
    /// How the reference sums the lights (`check --reference`).
    pub reference: ReferenceChoice,
    /// The knob errors the reference computes (the frame's lossy knobs; `sweep`: every
    /// row's), and what multiplies each knob's model in the ledger (1: as documented; the
    /// tests shrink it to show that a model too small fails).
    pub needs: Needs,
    pub knob_scale: f64,
    /// The frame's `max_error`: the report then says whether every compared pixel kept it.
    pub max_error: Option<MaxError>,
}

/// Which f64 reference a check compares with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReferenceChoice {
    // The doc lines are `check --help`'s text: numbers, not rustdoc links.
    /// The tree where the exact sum would cost more than 4e8 light evaluations (about a
    /// minute on two cores; `AUTO_TREE_WORK`), else exact.
    Auto,
    /// Every light at every pixel.
    Exact,
    /// Point lights without a range through the hierarchy, its enclosure within 1/16 of the
    /// shading-only tolerance (`REFERENCE_SHARE`).
    Tree,
}

/// The hierarchical reference may spend this fraction of the shading-only tolerance
/// (`rtol` and `atol`): its enclosure widens the check's by at most 1/16.
pub const REFERENCE_SHARE: f64 = 1.0 / 16.0;

/// Auto picks the tree above this many exact light evaluations (lights the tree would hold,
/// times pixels shaded): about a minute of the exact sum on two cores.
pub const AUTO_TREE_WORK: f64 = 4e8;

/// Ulps of a triangle's largest vertex colour that the rasterizer's f32 interpolation of a
/// vertex-lit colour may err by (plane-equation setup and evaluation, the perspective divide,
/// the screen position's magnitude against the triangle's size): a generous bound, which
/// moves nothing where the colours are of one size (it is then far below `rtol`).
pub const INTERP_ULPS: f64 = 128.0;

impl CheckSettings {
    /// Tolerances that follow f32 error growth: a few ulp per light term with `n` lights
    /// summed, plus each pixel's own `pow` error bound (its material's shininess on the
    /// specular terms, each spot light's exponent on that light) and, end to end, its
    /// highlights' sensitivity to the rasterized normal. No scene-wide exponent enters: one
    /// shininess-1e6 bead does not loosen the check of the rest of the image.
    pub fn for_frame(frame: &Frame) -> CheckSettings {
        let n = frame.lights.len().max(1) as f64;
        let f32_eps = f32::EPSILON as f64;
        CheckSettings {
            shading_only: Tolerance {
                atol: 1e-6,
                rtol: 1e-5 + n * f32_eps,
                pow_scale: 1.0,
                spec_alpha_scale: 0.0,
                interp_scale: 0.0,
            },
            // End to end also carries rasterization differences: fixed-point vertex snapping and
            // f32 transforms perturb interpolated normals by a few 1e-6, which a highlight
            // amplifies by about its shininess (measured: at most 4e-5 absolute, 2e-4 relative
            // on lit pixels at shininess 40-80).
            // A vertex-lit pixel's colour is interpolated in f32 from its triangle's vertex
            // colours: the plane equations' rounding is a few ulps of the largest of them
            // (INTERP_ULPS), which near a vertex at a light dwarfs the value interpolated.
            end_to_end: Tolerance {
                atol: 1e-4,
                rtol: 5e-4 + n * f32_eps,
                pow_scale: 1.0,
                spec_alpha_scale: 2e-5,
                interp_scale: INTERP_ULPS * f32_eps,
            },
            eps_end_to_end: 2e-3,
            eps_shading: 1e-5,
            max_excluded_fraction: 0.005,
            ulps_end_to_end: 16.0,
            ulps_shading: 4.0,
            reference: ReferenceChoice::Auto,
            needs: crate::knob_error::needs_for(
                &frame.knobs,
                &frame.projection,
                frame.width,
                frame.height,
            ),
            knob_scale: 1.0,
            max_error: None,
        }
    }
}

/// The outcome of a check.
#[derive(Clone, Debug)]
pub struct CheckReport {
    pub pass: bool,
    pub settings: CheckSettings,
    pub end_to_end: ErrorStats,
    pub shading_only: ErrorStats,
    pub excluded_limit: u64,
    pub gpu_ms: Option<f64>,
    pub width: u32,
    pub height: u32,
    /// What culling the frame got, and what it certified.
    pub culling: CullingReport,
    /// With `--sample N`: the pixels compared (else `None`: all of them).
    pub sampled: Option<u64>,
    /// The knobs the frame was rendered with (`crate::settings::Knobs`).
    pub knobs: crate::settings::Knobs,
    pub reference: ReferenceReport,
    /// With a `max_error`: the measured error against it (end to end).
    pub max_error: Option<MaxErrorReport>,
}

/// The measured error of a frame against its `max_error`, end to end: per compared pixel and
/// channel the distance from the GPU value to the reference interval over `E` at the
/// interval's lower end.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct MaxErrorReport {
    pub asked: MaxError,
    /// The largest measured error over `E` (<= 1: kept).
    pub measured_share_max: f64,
    pub worst_pixel: (u32, u32),
}

impl MaxErrorReport {
    fn new(asked: MaxError) -> MaxErrorReport {
        MaxErrorReport {
            asked,
            measured_share_max: 0.0,
            worst_pixel: (0, 0),
        }
    }

    /// Whether every compared channel kept `E`.
    pub fn met(&self) -> bool {
        self.measured_share_max <= 1.0
    }

    /// Hold one pixel's GPU value against `r`.
    fn record(&mut self, xy: (u32, u32), gpu: [f32; 4], r: &crate::lighting::Shaded) {
        for (c, &g) in gpu.iter().take(3).enumerate() {
            let g = g as f64;
            let (lo, hi) = (r.lo[c].min(r.hi[c]), r.lo[c].max(r.hi[c]));
            // A channel both saturate is not an error of the frame's.
            if g == f32::MAX as f64 && lo >= f32::MAX as f64 {
                continue;
            }
            let e = if g.is_finite() {
                (lo - g).max(g - hi).max(0.0)
            } else {
                f64::INFINITY
            };
            let share = e / self.asked.at(lo);
            if share.is_nan() || share > self.measured_share_max {
                self.measured_share_max = share;
                self.worst_pixel = xy;
            }
        }
    }
}

/// Which reference the check used, and what its enclosure cost the comparison.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct ReferenceReport {
    /// "exact" or "tree".
    pub method: &'static str,
    /// The tree's budget (`None` for the exact sum).
    pub budget: Option<Budget>,
    /// The largest half width of any enclosure, end to end or shading only (0: exact).
    pub bound_max: f64,
    /// Lights and nodes evaluated per shaded point, end to end.
    pub evaluations_per_point: f64,
}

/// The culling part of a check: the certified bound against the measured error.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CullingReport {
    /// "none", "tiled" or "clustered".
    pub culling: &'static str,
    /// The budget culling ran under, as a scene would set it (`light_cutoff = 1/256`,
    /// `light_error = 1/256`, `light_error = 0`: exact); empty without culling.
    pub budget: String,
    /// Largest certified bound of any pixel and channel (0 without culling).
    pub bound_max: f64,
    /// Compared pixels whose error exceeded their tolerance plus their bound, end to end or
    /// shading only (they are also counted as ill-conditioned or wrong there).
    pub bound_violations: u64,
    /// Lights each per-fragment-lit pixel evaluated (every non-ambient light without culling).
    pub lights_per_pixel_mean: f64,
    pub lights_per_pixel_max: u64,
}

impl CheckReport {
    /// The JSON object `check --json` prints.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = self.end_to_end.to_json();
        let mut s = self.shading_only.to_json();
        s["tolerance"] = json!(self.settings.shading_only);
        s["pass"] = json!(self.shading_only.pixels_wrong == 0);
        v["pass"] = json!(self.pass);
        v["tolerance"] = json!(self.settings.end_to_end);
        v["pixels_excluded_limit"] = json!(self.excluded_limit);
        v["gpu_ms"] = json!(self.gpu_ms);
        v["width"] = json!(self.width);
        v["height"] = json!(self.height);
        v["shading_only"] = s;
        let r = &self.reference;
        let what = match r.budget {
            None => "exact f64".to_string(),
            Some(b) => format!(
                "hierarchical f64 (light tree, enclosure <= {:.3e} x value + {:.3e})",
                b.rel, b.abs
            ),
        };
        v["reference"] = json!(match self.sampled {
            Some(n) => format!("{what} at {n} sampled pixels"),
            None => format!("{what}, full image"),
        });
        // The exact reference sums every light in f64 (lights with a range only where they
        // reach, which is the same sum: light_grid.rs); the tree encloses its sum within
        // `reference_bound`, which widens the comparison's interval.
        v["reference_method"] = json!(r.method);
        v["reference_bound"] = json!(r.bound_max);
        v["reference_budget"] = json!(r.budget);
        v["reference_evaluations_per_point"] = json!(r.evaluations_per_point);
        for (k, x) in json!(self.culling).as_object().into_iter().flatten() {
            v[k] = x.clone();
        }
        v["knobs"] = json!(self.knobs);
        v["max_error"] = match &self.max_error {
            Some(m) => json!({
                "asked": m.asked.name(),
                "measured_share_max": crate::metrics::json_number(m.measured_share_max),
                "worst_pixel": [m.worst_pixel.0, m.worst_pixel.1],
                "met": m.met(),
            }),
            None => serde_json::Value::Null,
        };
        v
    }
}

impl CheckSettings {
    /// Both tolerances multiplied by `s` (`check --tolerance-scale`): 0 demands bit-exact
    /// agreement with f64, which f32 never gives, so such a check fails.
    pub fn scaled(mut self, s: f64) -> CheckSettings {
        for t in [&mut self.end_to_end, &mut self.shading_only] {
            t.atol *= s;
            t.rtol *= s;
            t.pow_scale *= s;
            t.spec_alpha_scale *= s;
            t.interp_scale *= s;
        }
        self.ulps_end_to_end *= s;
        self.ulps_shading *= s;
        self.knob_scale *= s;
        self
    }
}

/// How to run a check.
#[derive(Clone, Copy)]
pub struct CheckOptions<'a> {
    /// Multiplies every tolerance (1: the documented ones).
    pub tolerance_scale: f64,
    /// Called with (rows done, rows in all) while the f64 reference renders.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// Compare only this many seeded random per-fragment-lit pixels (`check --sample N`): the
    /// exact f64 sum over every light at those pixels, for scenes too large for a full
    /// reference. `None`: every pixel.
    pub sample: Option<u32>,
    /// Which f64 reference (`check --reference`).
    pub reference: ReferenceChoice,
}

impl Default for CheckOptions<'_> {
    fn default() -> Self {
        CheckOptions {
            tolerance_scale: 1.0,
            progress: None,
            sample: None,
            reference: ReferenceChoice::Auto,
        }
    }
}

/// Render `scene` on the GPU and hold it against the reference.
pub fn check(ctx: &Context, scene: &Scene) -> Result<CheckReport> {
    check_with(ctx, scene, &CheckOptions::default())
}

/// [`check`] with a tolerance scale and a progress callback.
pub fn check_with(ctx: &Context, scene: &Scene, options: &CheckOptions<'_>) -> Result<CheckReport> {
    Checker::default().check(ctx, scene, options)
}

/// Checks of frames that share one exact image: one scene, size and camera rendered with
/// other culling, budgets, far field or G-buffer knobs. [`check`] computes the f64 reference
/// each time; a `Checker` keeps the last one and reuses it while the exact image is the same
/// (its knob models computed together, a superset serving every knob), so six culling modes
/// of one scene cost one reference, not six (the tests; `tools::max_error::audit`).
#[derive(Default)]
pub struct Checker {
    last: Option<Kept>,
    /// References computed so far.
    pub references: u64,
}

/// The reference a [`Checker`] keeps, what it was made for, and the last relights of it
/// (with the key of the G-buffer they read).
struct Kept {
    key: u64,
    needs: Needs,
    reference: ReferenceImage,
    relit: Option<(u64, Vec<Option<crate::light_tree::TreeSum>>)>,
}

impl Checker {
    /// [`check_with`], with the reference of an earlier call where the exact image is the
    /// same (the scene as it would be without its culling, budget and knob settings, the
    /// reference method, the sampled pixels) and it holds every knob model this frame needs.
    pub fn check(
        &mut self,
        ctx: &Context,
        scene: &Scene,
        options: &CheckOptions<'_>,
    ) -> Result<CheckReport> {
        scene.validate("scene")?;
        if !(options.tolerance_scale.is_finite() && options.tolerance_scale >= 0.0) {
            return Err(crate::Error::Invalid(format!(
                "tolerance scale {} must be finite and >= 0",
                options.tolerance_scale
            )));
        }
        if options.sample == Some(0) {
            return Err(crate::Error::Invalid(
                "--sample 0 compares no pixel: give N >= 1 (or leave it out to compare every \
                 pixel)"
                    .into(),
            ));
        }
        // check measures the scene's own knobs (against its max_error, where it has one).
        let frame = Frame::new(scene).with_knobs_as_given();
        let out = render_frame(
            ctx,
            &frame,
            &RenderOptions {
                read_gbuffer: true,
                lighting_repeats: 1,
            },
        )?;
        let mut settings = CheckSettings::for_frame(&frame).scaled(options.tolerance_scale);
        settings.reference = options.reference;
        settings.max_error = scene.render.max_error;
        let mask = options.sample.map(|n| sample_mask(&out, n));
        if mask.as_ref().is_some_and(|m| !m.contains(&true)) {
            // A verdict over no pixel would pass anything.
            return Err(crate::Error::Invalid(
                "--sample: the frame has no pixel lit per fragment to sample (nothing to \
                 compare); check it without --sample"
                    .into(),
            ));
        }
        let mask = mask.as_deref();
        let method = reference_method(&frame, &settings, mask);
        let key = exact_image_key(scene, &settings, method, mask);
        let needed = settings.needs;
        let reuse = self
            .last
            .as_ref()
            .is_some_and(|k| k.key == key && k.needs.union(&needed) == k.needs);
        if !reuse {
            // What the kept one computed too, where the image is the same.
            let needs = match &self.last {
                Some(k) if k.key == key => k.needs.union(&needed),
                _ => needed,
            };
            let mut s = settings;
            s.needs = needs;
            let reference = reference_with(&frame, &s, method, options.progress, mask);
            self.references += 1;
            self.last = Some(Kept {
                key,
                needs,
                reference,
                relit: None,
            });
        }
        let Some(kept) = self.last.as_mut() else {
            return Err(crate::Error::Invalid("check: no reference".into()));
        };
        // The relights read the G-buffer, which culling does not change: kept while it is
        // the same (and the lighting precision, which decides whether and how it relights).
        let g = gbuffer_key(&out, frame.knobs.precision);
        if kept.relit.as_ref().is_none_or(|(k, _)| *k != g) {
            let r = relights(&frame, &out, &settings, kept.reference.method, mask);
            kept.relit = Some((g, r));
        }
        let relit = kept.relit.as_ref().map_or(&[][..], |(_, r)| r.as_slice());
        Ok(compare_relit(
            &frame,
            &out,
            &settings,
            &kept.reference,
            mask,
            relit,
        ))
    }
}

/// The G-buffer a relight reads (positions, normals, ids), and the precision, as a key.
fn gbuffer_key(out: &RenderOutput, precision: crate::settings::Precision) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    if let Some(g) = &out.gbuffer {
        let bytes =
            |v: &[[f32; 4]]| -> Vec<u32> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        bytes(&g.position).hash(&mut h);
        bytes(&g.normal).hash(&mut h);
        g.ids.hash(&mut h);
    }
    format!("{precision:?}").hash(&mut h);
    h.finish()
}

/// What a frame's exact image depends on, as a key: the scene without the settings that
/// change only how it is rendered (culling, budget, knobs, `max_error`), the reference's
/// intervals (`eps`) and method, and the pixels it shades.
fn exact_image_key(
    scene: &Scene,
    settings: &CheckSettings,
    method: Method,
    sample: Option<&[bool]>,
) -> u64 {
    use std::hash::Hasher;
    struct Feed(std::collections::hash_map::DefaultHasher);
    impl std::fmt::Write for Feed {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            self.0.write(s.as_bytes());
            Ok(())
        }
    }
    let mut s = scene.clone();
    let r = &mut s.render;
    let defaults = crate::scene::builtin_scene().render;
    (r.culling, r.light_budget, r.knobs, r.max_error) = (
        defaults.culling,
        defaults.light_budget,
        defaults.knobs,
        None,
    );
    r.explicit.clear();
    let mut feed = Feed(std::collections::hash_map::DefaultHasher::new());
    // Debug writes every f64 exactly (shortest round trip): equal text, equal scenes.
    let _ = std::fmt::write(
        &mut feed,
        format_args!(
            "{:?} {:?} {:?} {:?}",
            s, settings.eps_end_to_end, method, sample
        ),
    );
    feed.0.finish()
}

/// `n` seeded random pixels among those the GPU lit per fragment (all of them if fewer).
pub fn sample_mask(out: &RenderOutput, n: u32) -> Vec<bool> {
    let mut lit: Vec<usize> = match &out.gbuffer {
        Some(g) => (0..g.ids.len())
            .filter(|&i| g.lit_per_fragment(i))
            .collect(),
        None => (0..out.hdr.len()).collect(),
    };
    let mut rng = crate::rng::SeededRng::new(0x5EED_C0DE);
    let n = (n as usize).min(lit.len());
    // A partial Fisher-Yates shuffle: the first n are a uniform sample.
    for k in 0..n {
        let j = k + (rng.unit() * (lit.len() - k) as f64) as usize;
        let last = lit.len() - 1;
        lit.swap(k, j.min(last));
    }
    let mut mask = vec![false; out.hdr.len()];
    for &i in &lit[..n] {
        mask[i] = true;
    }
    mask
}

/// [`compare`] at the pixels `mask` marks only (see [`sample_mask`]).
pub fn compare_sampled(
    frame: &Frame,
    out: &RenderOutput,
    settings: &CheckSettings,
    mask: &[bool],
) -> CheckReport {
    compare_with_progress(frame, out, settings, None, Some(mask))
}

/// Compare a GPU render (with its G-buffer) against the reference of the same frame.
pub fn compare(frame: &Frame, out: &RenderOutput, settings: &CheckSettings) -> CheckReport {
    compare_with_progress(frame, out, settings, None, None)
}

fn compare_with_progress(
    frame: &Frame,
    out: &RenderOutput,
    settings: &CheckSettings,
    progress: Option<&(dyn Fn(u64, u64) + Sync)>,
    sample: Option<&[bool]>,
) -> CheckReport {
    let reference = reference_for(frame, settings, progress, sample);
    compare_to(frame, out, settings, &reference, sample)
}

/// The f64 reference a check of `frame` compares with (at the pixels `sample` marks, or all),
/// for [`compare_to`]: `sweep` computes it once and compares every configuration with it.
pub fn reference_for(
    frame: &Frame,
    settings: &CheckSettings,
    progress: Option<&(dyn Fn(u64, u64) + Sync)>,
    sample: Option<&[bool]>,
) -> ReferenceImage {
    let method = reference_method(frame, settings, sample);
    reference_with(frame, settings, method, progress, sample)
}

/// [`reference_for`] summing the lights by `method` (`tools::max_error` picks its own).
pub fn reference_with(
    frame: &Frame,
    settings: &CheckSettings,
    method: Method,
    progress: Option<&(dyn Fn(u64, u64) + Sync)>,
    sample: Option<&[bool]>,
) -> ReferenceImage {
    let rows = frame.height as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let tick = |n: u64| {
        let d = done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        if let Some(p) = progress {
            p(d, rows);
        }
    };
    let (eps, needs) = (settings.eps_end_to_end, &settings.needs);
    render_reference_sampled(frame, eps, sample, method, needs, &tick)
}

/// What `settings.reference` resolves to for `frame` (shading the pixels `sample` marks).
pub fn reference_method(
    frame: &Frame,
    settings: &CheckSettings,
    sample: Option<&[bool]>,
) -> Method {
    let t = settings.shading_only;
    let tree = Method::Tree(Budget {
        rel: t.rtol * REFERENCE_SHARE,
        abs: t.atol * REFERENCE_SHARE,
    });
    match settings.reference {
        ReferenceChoice::Exact => Method::Exact,
        ReferenceChoice::Tree => tree,
        ReferenceChoice::Auto => {
            let held = frame.lights.iter().filter(|l| in_tree(l)).count() as f64;
            let pixels = sample.map_or(frame.width as f64 * frame.height as f64, |s| {
                s.iter().filter(|&&b| b).count() as f64
            });
            if held * pixels > AUTO_TREE_WORK {
                tree
            } else {
                Method::Exact
            }
        }
    }
}

/// Compare a GPU render (with its G-buffer) against `reference`, made by [`reference_for`]
/// for the same scene, size and `sample`. The frame's knobs may differ from the reference's
/// frame (the reference does not depend on them); its scene and camera may not.
pub fn compare_to(
    frame: &Frame,
    out: &RenderOutput,
    settings: &CheckSettings,
    reference: &ReferenceImage,
    sample: Option<&[bool]>,
) -> CheckReport {
    let relights = relights(frame, out, settings, reference.method, sample);
    compare_relit(frame, out, settings, reference, sample, &relights)
}

/// The shading-only relight of each compared texel lit per fragment (`None` elsewhere): the
/// f64 lighting of the GPU's own G-buffer position, normal and material, the lights summed
/// by `method`, on every core (with a million lights it costs as much as the reference).
/// It depends on the G-buffer, not on culling: a [`Checker`] keeps it.
pub fn relights(
    frame: &Frame,
    out: &RenderOutput,
    settings: &CheckSettings,
    method: Method,
    sample: Option<&[bool]>,
) -> Vec<Option<crate::light_tree::TreeSum>> {
    use rayon::prelude::*;
    let g = out.gbuffer.as_ref();
    let sum = LightSum::new(&frame.lights, method);
    // f64 lighting never reads the f32 G-buffer (it rebuilds each surface in f64).
    let relit = frame.knobs.precision != crate::settings::Precision::F64;
    // The G-buffer the relight reads is already quantized: of the knobs, only f16 lighting
    // moves the shading-only value.
    let relight_needs = Needs {
        f16: frame.knobs.precision == crate::settings::Precision::F16,
        ..Needs::NONE
    };
    (0..out.hdr.len())
        .into_par_iter()
        .map(|i| {
            let g = g.filter(|g| relit && g.lit_per_fragment(i))?;
            if sample.is_some_and(|s| !s[i]) {
                return None;
            }
            let m = frame.materials.get(g.ids[i][2] as usize)?;
            let p = glam::Vec4::from(g.position[i]).truncate().as_dvec3();
            let n = glam::Vec4::from(g.normal[i]).truncate().as_dvec3();
            let n = crate::math::normalize_or_zero(n);
            let eps = settings.eps_shading;
            Some(sum.shade_with(m, p, n, frame.specular, eps, &relight_needs))
        })
        .collect()
}

/// [`compare_to`] with the shading-only relights already made ([`relights`]).
pub fn compare_relit(
    frame: &Frame,
    out: &RenderOutput,
    settings: &CheckSettings,
    reference: &ReferenceImage,
    sample: Option<&[bool]>,
    relights: &[Option<crate::light_tree::TreeSum>],
) -> CheckReport {
    let w = frame.width;
    // A broken shader fails every pixel: classify at most a few reference renders' worth.
    let budget = (8 * frame.width as u64 * frame.height as u64 * frame.lights.len().max(1) as u64)
        .max(10_000_000);
    let mut cmp = Comparison {
        frame,
        settings,
        ledger: LedgerRules::new(frame, out, settings.knob_scale),
        classify_e2e: Classifier::new(settings.ulps_end_to_end, budget),
        classify_sh: Classifier::new(settings.ulps_shading, budget),
        e2e: ErrorStats::default(),
        sh: ErrorStats::default(),
        bound_max: reference.bound_max,
    };
    let g = out.gbuffer.as_ref();
    let kept = settings.max_error.and_then(|e| {
        measured_against(frame, out, reference, sample, &[e])
            .into_iter()
            .next()
    });
    let mut culling = CullingReport {
        culling: out.report.culling.map_or("none", |p| p.culling.name()),
        budget: match out.report.culling {
            Some(_) => budget_text(frame.light_budget),
            None => String::new(),
        },
        ..Default::default()
    };
    let (mut lit, mut evaluated) = (0u64, 0u64);
    let plain_lights = frame.non_ambient_lights() as u64;
    let far_field = out.report.culling.is_some_and(|p| p.far_field);
    let relit = frame.knobs.precision != crate::settings::Precision::F64;
    for (i, (gpu, r)) in out.hdr.iter().zip(&reference.pixels).enumerate() {
        let at = At {
            xy: (i as u32 % w, i as u32 / w),
            seed: i as u64,
            gpu: *gpu,
        };
        // What culling dropped here is at most `bound` (every term is >= 0): the culled value
        // may lie that far below the exact one.
        let bound = out.report.bound.as_ref().map_or(glam::DVec3::ZERO, |b| {
            glam::Vec4::from(b[i]).truncate().as_dvec3()
        });
        // A certified far field errs either way by up to its share of the bound.
        let culled = Slack {
            below: bound,
            above: if far_field { bound } else { glam::DVec3::ZERO },
            saturation: cmp.ledger.saturation,
        };
        if let Some(g) = g {
            if g.lit_per_fragment(i) {
                let n = match &out.report.bound {
                    Some(b) => b[i][3] as u64,
                    None => plain_lights,
                };
                lit += 1;
                evaluated += n;
                culling.lights_per_pixel_max = culling.lights_per_pixel_max.max(n);
                culling.bound_max = culling.bound_max.max(bound.max_element());
            }
        }
        // The culling statistics cover every pixel; the comparison only the sampled ones.
        if sample.is_some_and(|s| !s[i]) {
            continue;
        }
        let failed_before = cmp.e2e.pixels_failed + cmp.sh.pixels_failed;
        let ids = g.map(|g| g.ids[i]);
        cmp.end_to_end(&at, r, ids, culled);
        // Shading only: relight the GPU's own G-buffer texel. Not with precision = "f64",
        // whose lighting never reads the f32 G-buffer (it rebuilds each surface in f64, and
        // end to end is then the whole comparison).
        if let (Some(g), Some(ids), true) = (g, ids, relit) {
            cmp.shading_only(&at, g, i, ids, relights[i], culled);
        }
        if out.report.culling.is_some()
            && cmp.e2e.pixels_failed + cmp.sh.pixels_failed > failed_before
        {
            culling.bound_violations += 1;
        }
    }
    if lit > 0 {
        culling.lights_per_pixel_mean = evaluated as f64 / lit as f64;
    }
    let pixels = sample.map_or(w as u64 * frame.height as u64, |s| {
        s.iter().filter(|&&b| b).count() as u64
    });
    let limit = (pixels as f64 * settings.max_excluded_fraction).ceil() as u64;
    let limit = limit.max(4);
    let (e2e, sh) = (cmp.e2e, cmp.sh);
    let pass = e2e.pixels_wrong == 0
        && sh.pixels_wrong == 0
        && e2e.nan_count == 0
        && e2e.inf_count == 0
        && e2e.pixels_excluded <= limit
        && kept.is_none_or(|k| k.met());
    CheckReport {
        pass,
        settings: *settings,
        end_to_end: e2e,
        shading_only: sh,
        excluded_limit: limit,
        gpu_ms: out.timings.as_ref().map(|t| t.image_ms()),
        width: w,
        height: frame.height,
        culling,
        sampled: sample.map(|_| pixels),
        knobs: frame.knobs,
        reference: ReferenceReport {
            method: reference.method.name(),
            budget: match reference.method {
                Method::Tree(b) => Some(b),
                Method::Exact => None,
            },
            bound_max: cmp.bound_max,
            evaluations_per_point: reference.evaluations as f64 / reference.shaded.max(1) as f64,
        },
        max_error: kept,
    }
}

/// One compared pixel: where, its classifier seed and the GPU's value.
struct At {
    xy: (u32, u32),
    seed: u64,
    gpu: [f32; 4],
}

/// A comparison's running state: the rules, the classifiers and both statistics.
struct Comparison<'a> {
    frame: &'a Frame,
    settings: &'a CheckSettings,
    ledger: LedgerRules,
    classify_e2e: Classifier,
    classify_sh: Classifier,
    e2e: ErrorStats,
    sh: ErrorStats,
    /// The largest enclosure half width of the reference and the relights.
    bound_max: f64,
}

impl Comparison<'_> {
    /// End to end: the GPU pixel against the reference surface it shows (`ids`: the
    /// G-buffer's, where read back).
    fn end_to_end(&mut self, at: &At, r: &RefPixel, ids: Option<[u32; 4]>, culled: Slack) {
        let (frame, eps, tol) = (
            self.frame,
            self.settings.eps_end_to_end,
            self.settings.end_to_end,
        );
        let (gpu, e2e) = (at.gpu, &mut self.e2e);
        e2e.count_non_finite(gpu);
        let same =
            ids.is_none_or(|ids| ids[0] == r.object && (r.object == 0 || ids[1] == r.primitive));
        // Where surfaces are closer in depth than the depth buffer resolves, the device may
        // show any of them: compare with the one it shows.
        let alternative = ids.and_then(|ids| {
            r.alternatives
                .iter()
                .flatten()
                .find(|a| a.object == ids[0] && a.primitive == ids[1])
        });
        if same {
            let (l, slack) = self.ledger.end_to_end(&r.shaded, tol, culled);
            e2e.ledger.record(&l);
            if !e2e.compare_short(at.xy, gpu, &r.shaded, tol, slack) {
                let range = self
                    .classify_e2e
                    .surface_range(frame, &r.surface, eps, at.seed);
                e2e.classify(range.map(|r| within(gpu, &r, tol, slack)));
            }
        } else if let Some(alt) = alternative {
            e2e.pixels_depth_ambiguous += 1;
            // Out of tolerance of the nearest surface but showing one the depth buffer cannot
            // separate from it: ill-conditioned (if it matches the one it shows).
            let (_, near_slack) = self.ledger.end_to_end(&r.shaded, tol, culled);
            let differs = !within(gpu, &r.shaded, tol, near_slack);
            let (l, slack) = self.ledger.end_to_end(&alt.shaded, tol, culled);
            e2e.ledger.record(&l);
            if e2e.compare_short(at.xy, gpu, &alt.shaded, tol, slack) {
                if differs {
                    e2e.pixels_failed += 1;
                    e2e.classify(Some(true));
                }
            } else {
                let range = self
                    .classify_e2e
                    .surface_range(frame, &alt.surface, eps, at.seed);
                e2e.classify(range.map(|r| within(gpu, &r, tol, slack)));
            }
        } else {
            e2e.exclude();
        }
    }

    /// Shading only: the GPU pixel against the relight of its own G-buffer texel `i`
    /// (`relight`), or, for a vertex-lit pixel, against the colour it copied.
    fn shading_only(
        &mut self,
        at: &At,
        g: &GBuffer,
        i: usize,
        ids: [u32; 4],
        relight: Option<crate::light_tree::TreeSum>,
        culled: Slack,
    ) {
        let (frame, gpu, sh) = (self.frame, at.gpu, &mut self.sh);
        if g.lit_per_fragment(i) {
            let p = glam::Vec4::from(g.position[i]).truncate().as_dvec3();
            let n = glam::Vec4::from(g.normal[i]).truncate().as_dvec3();
            let n = crate::math::normalize_or_zero(n);
            let tol = self.settings.shading_only;
            sh.count_non_finite(gpu);
            // A material id the scene does not have is a GPU error: a NaN reference fails.
            // (`relights` holds the relight of every compared texel whose material exists.)
            match (frame.materials.get(ids[2] as usize), relight) {
                (Some(m), Some(t)) => {
                    let (lights, model) = (&frame.lights, frame.specular);
                    self.bound_max = self.bound_max.max(t.bound.max_element());
                    let want = t.shaded;
                    let (l, slack) = self.ledger.shading_only(&want, tol, culled, t.bound);
                    sh.ledger.record(&l);
                    if !sh.compare_short(at.xy, gpu, &want, tol, slack) {
                        let range = self.classify_sh.fragment_range(
                            lights,
                            m,
                            p,
                            n,
                            model,
                            self.settings.eps_shading,
                            at.seed,
                        );
                        sh.classify(range.map(|r| within(gpu, &r, tol, slack)));
                    }
                }
                _ => {
                    sh.compare(at.xy, gpu, &exact(glam::DVec3::NAN), tol);
                    sh.classify(Some(false));
                }
            }
        } else if ids[0] != 0 {
            // Vertex-lit pixels are copied through the lighting pass unchanged (saturated at
            // f32's largest value where their radiance overflowed).
            // (With hdr = "f16", rounded to f16 on the way: the ledger's hdr term.)
            let copied = g.color[i].map(crate::renderer::saturate_f32);
            let c = exact(glam::Vec4::from(copied).truncate().as_dvec3());
            let plain = Tolerance::plain(0.0, 0.0);
            if glam::Vec4::from(gpu).truncate() != glam::Vec4::from(copied).truncate() {
                let (l, slack) = self.ledger.copied(&c);
                sh.ledger.record(&l);
                if !sh.compare_short(at.xy, gpu, &c, plain, slack) {
                    sh.classify(Some(false));
                }
            }
        }
    }
}

/// The reference value a GPU pixel showing surface `ids` is held to: the nearest surface's,
/// or, where the depth buffer cannot separate surfaces, the one the GPU shows (`None`: it
/// shows neither, and the pixel is excluded).
fn shown(
    ids: Option<[u32; 4]>,
    r: &crate::reference::RefPixel,
) -> Option<&crate::lighting::Shaded> {
    let Some(ids) = ids else {
        return Some(&r.shaded);
    };
    if ids[0] == r.object && (r.object == 0 || ids[1] == r.primitive) {
        return Some(&r.shaded);
    }
    r.alternatives
        .iter()
        .flatten()
        .find(|a| a.object == ids[0] && a.primitive == ids[1])
        .map(|a| &a.shaded)
}

/// The frame's measured error against each of `es`, as `check` holds a frame to its own
/// `max_error` (end to end, over the compared pixels: `sample`'s, or all). `sweep` measures
/// every row against every `E` it was asked for with it.
pub fn measured_against(
    frame: &Frame,
    out: &RenderOutput,
    reference: &ReferenceImage,
    sample: Option<&[bool]>,
    es: &[MaxError],
) -> Vec<MaxErrorReport> {
    let w = frame.width;
    let mut reports: Vec<MaxErrorReport> = es.iter().map(|&e| MaxErrorReport::new(e)).collect();
    let g = out.gbuffer.as_ref();
    for (i, (gpu, r)) in out.hdr.iter().zip(&reference.pixels).enumerate() {
        if sample.is_some_and(|s| !s[i]) {
            continue;
        }
        if let Some(want) = shown(g.map(|g| g.ids[i]), r) {
            for k in &mut reports {
                k.record((i as u32 % w, i as u32 / w), *gpu, want);
            }
        }
    }
    reports
}

impl CheckReport {
    /// The line `check` prints.
    pub fn summary(&self) -> String {
        let e = &self.end_to_end;
        let sh = &self.shading_only;
        format!(
            "{}: end to end max abs {:.3e}, max rel {:.3e}, PSNR {:.1} dB over {} pixels ({} excluded, limit {}; \
             {} ill-conditioned, {} wrong); shading only max abs {:.3e}, max rel {:.3e} over {} pixels \
             ({} ill-conditioned, {} wrong); NaN {}, Inf {}",
            if self.pass { "PASS" } else { "FAIL" },
            e.max_abs_error,
            e.max_rel_error,
            e.psnr_db(),
            e.pixels_compared,
            e.pixels_excluded,
            self.excluded_limit,
            e.pixels_ill_conditioned,
            e.pixels_wrong,
            sh.max_abs_error,
            sh.max_rel_error,
            sh.pixels_compared,
            sh.pixels_ill_conditioned,
            sh.pixels_wrong,
            e.nan_count,
            e.inf_count
        ) + &self.rests_on()
            + &self.max_error.map_or(String::new(), |m| {
            format!(
                "; max_error {} {}: measured at most {:.3} x E (pixel {}, {})",
                m.asked.name(),
                if m.met() { "kept" } else { "NOT kept" },
                m.measured_share_max,
                m.worst_pixel.0,
                m.worst_pixel.1
            )
        })
    }
}

impl CheckReport {
    /// What the end-to-end verdict rests on: each source of the error ledger beyond f32's
    /// arithmetic that reaches a compared pixel, with its largest bound, the settings that
    /// make it, and how it compares with the f32 tolerance (docs/accuracy.md, "The error
    /// ledger"). A pass whose ledger is mostly a culling bound says so.
    pub fn rests_on(&self) -> String {
        let maxima = self.end_to_end.ledger.source_max();
        let f32_max = maxima[0].1;
        let p = |x: f64| crate::math::plain_digits(x, 3);
        let mut parts = vec![format!("f32 tolerance up to {}", p(f32_max))];
        for (name, max) in maxima.into_iter().skip(1).filter(|(_, m)| *m > 0.0) {
            let what = match name {
                "culling" => format!(
                    "culling's certified bound ({}, {})",
                    self.culling.culling, self.culling.budget
                ),
                "reference" => "the reference's own interval".to_string(),
                knob => format!("{knob} = {}", knob_value(&self.knobs, knob)),
            };
            let times = match f32_max > 0.0 {
                true => format!(", {}x the f32 tolerance", p(max / f32_max)),
                false => String::new(),
            };
            parts.push(format!("{what} up to {}{times}", p(max)));
        }
        format!("; resting on: {}", parts.join("; "))
    }
}

/// A budget as a scene file sets it.
fn budget_text(b: crate::settings::LightBudget) -> String {
    use crate::settings::LightBudget;
    let p = crate::math::plain;
    match b {
        b if b.is_exact() => "light_error = 0 (exact)".into(),
        LightBudget::Error(e) => format!("light_error = {}", p(e)),
        LightBudget::Relative(e, r) => {
            format!("light_error = {}, light_error_relative = {}", p(e), p(r))
        }
        LightBudget::Cutoff(t) => format!("light_cutoff = {}", p(t)),
    }
}

/// A lossy knob's value by its ledger name (the ledger's sources are knob names).
fn knob_value(knobs: &crate::settings::Knobs, name: &str) -> String {
    crate::settings::KNOBS
        .iter()
        .find(|k| k.name == name)
        .map_or("?".into(), |k| {
            let mut s = crate::scene::builtin_scene().render;
            s.knobs = *knobs;
            k.get(&s)
        })
}

/// Which ledger terms a frame's pixels get (docs/accuracy.md, "The error ledger").
struct LedgerRules {
    /// The frame's knob models (`knob_error::needs_for`: which the reference computed).
    knobs: Needs,
    hdr_f16: bool,
    batches: u32,
    scale: f64,
    saturation: f64,
}

impl LedgerRules {
    fn new(frame: &Frame, out: &RenderOutput, scale: f64) -> LedgerRules {
        let hdr_f16 = frame.knobs.hdr == crate::settings::Hdr::F16;
        let (w, h) = (frame.width, frame.height);
        LedgerRules {
            knobs: crate::knob_error::needs_for(&frame.knobs, &frame.projection, w, h),
            hdr_f16,
            batches: out.report.batches.count,
            scale,
            // f16's spacing below 65504 is 32: a value within it may round up to the maximum.
            saturation: if hdr_f16 {
                crate::knob_error::F16_MAX - 32.0
            } else {
                f32::MAX as f64
            },
        }
    }

    /// A knob model's term: `x` scaled where the frame uses the knob, else 0.
    fn term(&self, on: bool, x: glam::DVec3) -> glam::DVec3 {
        if on {
            self.scale * x
        } else {
            glam::DVec3::ZERO
        }
    }

    fn hdr(&self, r: &crate::lighting::Shaded) -> glam::DVec3 {
        if self.hdr_f16 {
            hdr_f16_error(r.hi.abs().max(r.lo.abs()), self.batches) * self.scale
        } else {
            glam::DVec3::ZERO
        }
    }

    /// The ledger of an end-to-end pixel and the slack it gives the comparison.
    fn end_to_end(
        &self,
        r: &crate::lighting::Shaded,
        tol: Tolerance,
        culled: Slack,
    ) -> (Ledger, Slack) {
        // The reference may hold other knobs' models too (`sweep`: every row's).
        let (k, on) = (&r.knob, &self.knobs);
        let l = Ledger {
            f32: tol.bound(r),
            reference: (r.value - r.lo).max(r.hi - r.value),
            culling: culled.below.max(culled.above),
            normals: self.term(on.oct16, k.oct16) + self.term(on.oct8, k.oct8),
            positions: self.term(on.depth.is_some(), k.depth),
            precision: self.term(on.f16, k.f16),
            hdr: self.hdr(r),
        };
        (l, culled.widened(l.knobs()))
    }

    /// The same for a shading-only relight (the G-buffer's quantization is in its inputs):
    /// `tree` the hierarchical reference's enclosure half width.
    fn shading_only(
        &self,
        r: &crate::lighting::Shaded,
        tol: Tolerance,
        culled: Slack,
        tree: glam::DVec3,
    ) -> (Ledger, Slack) {
        let l = Ledger {
            f32: tol.bound(r),
            reference: (r.value - r.lo).max(r.hi - r.value).max(tree),
            culling: culled.below.max(culled.above),
            precision: self.term(self.knobs.f16, r.knob.f16),
            hdr: self.hdr(r),
            ..Ledger::default()
        };
        (l, culled.widened(l.knobs()))
    }

    /// A vertex-lit colour copied to the output: only the output's rounding.
    fn copied(&self, c: &crate::lighting::Shaded) -> (Ledger, Slack) {
        let l = Ledger {
            hdr: self.hdr(c),
            ..Ledger::default()
        };
        let slack = Slack {
            saturation: self.saturation,
            ..Slack::ZERO
        };
        (l, slack.widened(l.hdr))
    }
}
