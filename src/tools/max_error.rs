//! `max_error`: the user states the error, the planner picks the knobs that keep it at the
//! least predicted time (docs/plans.md, "max_error").
//!
//! 1. **The ledger of every candidate, per pixel.** One f64 pass over the frame (the CPU
//!    reference, [`crate::reference`]) computes at every pixel and channel the exact value's
//!    interval and each lossy knob's error model (`crate::knob_error`: octahedral normals,
//!    positions from depth, f16 lighting), to which the f32 tolerance `check` holds the pixel
//!    to, f64's own rounding and the f16 output's rounding are added. A candidate's G-buffer
//!    formats (precision, normals, positions, output) fix its ledger: the sum of its terms,
//!    divided by `E` at the pixel's value ([`MaxError::at`] of the interval's lower end), is
//!    the share of `E` it spends; its worst pixel is where the share peaks.
//! 2. **Culling gets what is left.** A candidate whose ledger peaks at a share `R < 1` may
//!    cull with a certified budget of `(1 - R) x (1 - MARGIN)` of `E`'s envelope
//!    ([`MaxError::envelope`]: `light_error` and `light_error_relative`), which the culling
//!    pass guarantees per pixel: the sum stays below `E` everywhere.
//! 3. **The cheapest that keeps it.** Every candidate's GPU time comes from the device's cost
//!    model ([`crate::tools::cost_model`]); how many lights a culled pixel evaluates is known
//!    only once the culling pass has run, so the planner renders the frame once culled (the
//!    probe) when culling could pay at all, and reads it from the frame itself.
//!
//! 4. **Not decided by noise.** Every time the plan rests on was measured until it repeats
//!    ([`crate::tools::cost_model::measure_rounds`]), and what spread is left (the calibration's,
//!    the anchor's, the probe's, at least [`NOISE`]) makes each prediction a band: a candidate
//!    beats another only where their bands do not overlap. Among those within noise of the
//!    fastest, the one that changes the fewest knobs wins (then the smaller ledger), so the
//!    same command on the same machine plans the same frame ([`select`]).
//!
//! Knobs the scene file or the command line set explicitly stay as set; where they spend more
//! than `E` the plan says so ([`Choice::kept`] false) rather than refusing. An `E` that no
//! configuration keeps is refused before anything is rendered, with the smallest one that is.

use std::fmt::Write as _;

use glam::DVec3;
use serde_json::json;

use crate::check::{reference_with, CheckSettings, AUTO_TREE_WORK};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::knob_error::{hdr_f16_error, needs_for, Needs};
use crate::light_tree::{in_tree, Budget, Method};
use crate::reference::{ReferenceImage, Surface};
use crate::renderer::{RenderOptions, RenderOutput, Renderer, Timings};
use crate::scene::Scene;
use crate::settings::{
    Culling, Hdr, Knobs, LightBudget, MaxError, Normals, Positions, Precision, RenderSettings,
    KNOBS, TILES,
};
use crate::tools::cost_model::{
    fastest_rounds, mean_kept, output_bytes, Config, CostModel, Prediction, Source, Workload, POWS,
};
use crate::vk::Context;

/// The share of culling's leftover budget kept back: the f32 tolerance is a model of
/// f32's error, not a proof, and this keeps a culled frame clear of its edge.
pub const MARGIN: f64 = 0.125;

/// The least relative uncertainty of a predicted time: the cost model's own resolution (a
/// linear model of a few coefficients, calibrated on a plane, predicts other scenes' times no
/// closer than this), to which the measured spreads are added.
pub const NOISE: f64 = 0.10;

/// Most non-ambient lights the anchor frame keeps.
pub const ANCHOR_LIGHTS: usize = 64;

/// The scene's own frame, at its size, measured once brute force with an even stride of at
/// most [`ANCHOR_LIGHTS`] of its lights: what its geometry, light types, materials and plan
/// cost against the calibration plane.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Anchor {
    pub lights: usize,
    pub measured_gbuffer_ms: f64,
    pub measured_lighting_ms: f64,
    pub scale_gbuffer: f64,
    pub scale_lighting: f64,
    /// Its lighting measured at each tile size the plan may choose ([`TILES`] order; 0 where
    /// not measured), and what that makes of the calibration's tile factors (the plane's
    /// relative tile costs need not hold for the scene's size and coverage).
    pub measured_tile_ms: [f64; 3],
    pub tile_scale: [f64; 3],
    /// The largest relative spread of its measurements
    /// ([`crate::tools::cost_model::measure_rounds`]).
    pub spread: f64,
}

fn anchor(ctx: &Context, scene: &Scene, model: &CostModel, tiles: &[u32]) -> Result<Anchor> {
    let mut s = scene.clone();
    s.render.culling = Culling::None;
    // Every ambient light and an even stride of the others, at most ANCHOR_LIGHTS.
    let others = s.lights.iter().filter(|l| !l.is_ambient()).count();
    let stride = others.div_ceil(ANCHOR_LIGHTS).max(1);
    let mut k = 0;
    s.lights.retain(|l| {
        let keep = l.is_ambient() || k % stride == 0;
        if !l.is_ambient() {
            k += 1;
        }
        keep
    });
    let frame = Frame::new(&s).with_knobs_as_given();
    let own = frame.knobs.tile;
    let mut r = Renderer::new(ctx)?;
    // Once to compile, then timed until the time repeats (the fastest timing); the scene's
    // own tile first, then every other tile the plan may choose, lighting only.
    let measured = (|| {
        let first = r.render_frame(
            ctx,
            &frame,
            &RenderOptions {
                read_gbuffer: true,
                lighting_repeats: 1,
            },
        )?;
        // The scene's own tile and every other the plan may choose, each compiled first,
        // then timed in interleaved rounds until each repeats (a slow spell falls on all).
        let mut variants = vec![(own, frame.clone())];
        for &t in tiles.iter().filter(|&&t| t != own) {
            let mut f = frame.clone();
            f.knobs.tile = t;
            r.render_frame(ctx, &f, &RenderOptions::default())?; // compiles its pipeline
            variants.push((t, f));
        }
        let (mut best, spread) = fastest_rounds(
            variants.len(),
            |k| {
                let out = r.render_frame(ctx, &variants[k].1, &RenderOptions::default())?;
                Ok(out.timings.unwrap_or_default())
            },
            |t: &Timings| t.gbuffer_ms + t.lighting_total_ms(),
            |_| {},
        )?;
        let times = best.remove(0);
        let mut per_tile = [0.0; 3];
        for ((t, _), tt) in variants.iter().skip(1).zip(&best) {
            let at = TILES.iter().position(|x| x == t).unwrap_or(0);
            per_tile[at] = tt.lighting_total_ms();
        }
        Ok::<_, Error>((first, times, per_tile, spread))
    })();
    r.destroy(ctx);
    let (out, times, mut measured_tile_ms, spread) = measured?;
    let gbuffer_ms = times.gbuffer_ms;
    let lighting = times.lighting_total_ms();
    let own_at = TILES.iter().position(|&x| x == own).unwrap_or(1);
    measured_tile_ms[own_at] = lighting;
    // Each measured tile's cost relative to the scene's own, over the calibration's ratio.
    let mut tile_scale = [1.0; 3];
    for (k, &m) in measured_tile_ms.iter().enumerate() {
        let model_ratio = model.tile_factor[k] / model.tile_factor[own_at];
        if m > 0.0 && lighting > 0.0 && model_ratio > 0.0 {
            tile_scale[k] = (m / lighting) / model_ratio;
        }
    }
    let lit = out.gbuffer.as_ref().map_or(0.0, |g| g.lit_pixels() as f64);
    let plan = crate::plan::Plan::for_frame(&frame);
    let k = &frame.knobs;
    let bytes = plan.gbuffer_bytes_per_pixel(k) as f64 + output_bytes(k.hdr);
    let px = frame.width as f64 * frame.height as f64;
    let work = Workload::new(px, lit, frame.non_ambient_lights() as f64, bytes);
    let cfg = Config {
        precision: k.precision,
        pow: k.pow,
        tile: k.tile,
        culled: false,
    };
    let pred = model.predict(&cfg, &work).unwrap_or_default();
    let ratio = |m: f64, p: f64| if m > 0.0 && p > 0.0 { m / p } else { 1.0 };
    Ok(Anchor {
        lights: frame.non_ambient_lights(),
        measured_gbuffer_ms: gbuffer_ms,
        measured_lighting_ms: lighting,
        scale_gbuffer: ratio(gbuffer_ms, pred.gbuffer_ms),
        scale_lighting: ratio(lighting, pred.lighting_ms),
        measured_tile_ms,
        tile_scale,
        spread,
    })
}

/// The ledger sources a plan reports, in order.
pub const SOURCES: [&str; 6] = [
    "arithmetic",
    "culling",
    "normals",
    "positions",
    "precision",
    "hdr",
];

/// Progress through the planner's stages: (what runs now, steps done, steps).
pub type Stage<'a> = &'a (dyn Fn(&str, u64, u64) + Sync);

/// How to plan (for any `E`).
pub struct PlanOptions<'a> {
    /// The cost model's cache folder (`None`: calibrate, do not cache).
    pub cache: Option<std::path::PathBuf>,
    /// Calibrate even where a calibration is cached.
    pub recalibrate: bool,
    /// Called with (rows done, rows) while the ledger pass runs.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// Called with what runs now and (steps done, steps) through the rest: the calibration
    /// (when one runs), the anchor frame, the culling probe.
    pub stage: Option<Stage<'a>>,
}

/// One configuration the planner weighed.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// The knobs, culling and budget it renders with.
    pub knobs: Knobs,
    pub culling: Culling,
    pub light_budget: LightBudget,
    /// The knobs that differ from the scene's, `k=v` (or "scene's own").
    pub label: String,
    pub predicted: Prediction,
    /// The ledger at its worst pixel over `E` there (<= 1 keeps `E`; infinite: a budget
    /// culling cannot certify).
    pub share: f64,
    /// Its worst pixel and channel.
    pub worst: (u32, u32, usize),
    /// Each source's share of `E` at the worst pixel ([`SOURCES`] order).
    pub shares: [f64; 6],
    /// Each source's largest share of `E` over the image.
    pub source_max: [f64; 6],
    pub keeps: bool,
    /// How many knobs (and culling settings) it changes from the scene's: among candidates
    /// within noise of each other, the fewest wins.
    pub changes: usize,
    /// The relative uncertainty of its predicted time (at least [`NOISE`]).
    pub noise: f64,
}

/// The probe: the frame rendered once with culling, for the lights a culled pixel evaluates.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Probe {
    pub light_error: f64,
    pub light_error_relative: f64,
    pub lights_per_pixel_mean: f64,
    /// Its GPU time (compilation excluded: rendered once untimed, then timed until steady).
    pub measured_ms: f64,
    /// The relative spread of that measurement.
    pub spread: f64,
}

/// What the planner chose, and why.
#[derive(Clone, Debug)]
pub struct Choice {
    pub max_error: MaxError,
    pub chosen: Candidate,
    /// Runners-up: the next fastest that keep `E`, and the fastest of those that do not.
    pub rejected: Vec<(Candidate, String)>,
    /// The candidates that keep `E` whose predicted times are within noise of the fastest
    /// (the chosen one among them): the choice between them was not made by time.
    pub within_noise: Vec<String>,
    /// Whether the chosen configuration keeps `E` (false only where explicit knobs spend more).
    pub kept: bool,
    /// The explicitly set knobs the planner left as they were.
    pub explicit: Vec<String>,
    pub cost_model: Source,
    /// The cost model's calibration spread ([`CostModel::spread`]).
    pub model_spread: f64,
    pub probe: Option<Probe>,
    pub anchor: Anchor,
    /// How the ledger pass summed the lights ("exact" or "tree") and its pixels.
    pub reference: &'static str,
    pub pixels: u64,
    /// Wall time of the planning (ledger pass, probe, calibration if one ran), ms.
    pub planning_ms: f64,
    pub candidates: usize,
}

/// Per pixel and channel: each term of the ledger, and where `E` is read.
struct PixelLedger {
    xy: (u32, u32),
    /// The exact value's interval's lower end: `E` is [`MaxError::at`] of it.
    lo: DVec3,
    /// f32 lighting: the tolerance `check` holds it to; f64 lighting: its own rounding.
    f32: DVec3,
    f64: DVec3,
    oct16: DVec3,
    oct8: DVec3,
    depth: DVec3,
    f16: DVec3,
    /// The f16 output's rounding.
    hdr: DVec3,
    /// The largest magnitude of the exact value (a relative culling budget's scale).
    magnitude: DVec3,
}

impl PixelLedger {
    /// The terms of `f`'s formats (precision, normals, positions, output: what fixes a
    /// candidate's ledger) and the culling term `cull`, [`SOURCES`] order, channel `c`.
    fn terms(&self, f: &Knobs, cull: f64, c: usize) -> [f64; 6] {
        let f64_lighting = f.precision == Precision::F64;
        let arithmetic = if f64_lighting {
            self.f64[c]
        } else {
            self.f32[c]
        };
        // f64 lighting rebuilds each surface: G-buffer formats move nothing it reads.
        let normals = match (f64_lighting, f.normals) {
            (true, _) | (_, Normals::F32) => 0.0,
            (_, Normals::Oct16) => self.oct16[c],
            (_, Normals::Oct8) => self.oct8[c],
        };
        let positions = match (f64_lighting, f.positions) {
            (false, Positions::Depth) => self.depth[c],
            _ => 0.0,
        };
        let precision = if f.precision == Precision::F16 {
            self.f16[c]
        } else {
            0.0
        };
        let hdr = if f.hdr == Hdr::F16 { self.hdr[c] } else { 0.0 };
        [arithmetic, cull, normals, positions, precision, hdr]
    }
}

/// What culling certifies at a pixel of magnitude `m` under `budget` (infinite for a cutoff:
/// nothing is promised in advance).
fn culling_term(budget: LightBudget, m: f64) -> f64 {
    match budget {
        LightBudget::Error(e) => e,
        LightBudget::Relative(e, r) => e.max(r * m),
        LightBudget::Cutoff(_) => f64::INFINITY,
    }
}

/// f64 lighting's own error at a pixel: the output's rounding to f32 (round to nearest:
/// OpFConvert), the f64 sum (a few ulps per light) and f64 pow (f32's pow bound scaled to
/// f64's ulp).
fn f64_error(mag: DVec3, pow_err: DVec3, lights: usize) -> DVec3 {
    let u64 = f64::EPSILON;
    mag * (2f64.powi(-24) + 4.0 * (lights as f64 + 4.0) * u64) + pow_err * 2f64.powi(-29)
}

/// The ledger pass: every pixel's terms (`reference` rendered with every knob model).
fn ledger_pass(
    frame: &Frame,
    reference: &ReferenceImage,
    settings: &CheckSettings,
    batches: u32,
) -> Vec<PixelLedger> {
    let tol = settings.end_to_end;
    let w = frame.width;
    let bg = frame.background.abs();
    reference
        .pixels
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let xy = (i as u32 % w, i as u32 / w);
            let s = &r.shaded;
            let lo = s.lo.min(s.hi);
            let mag = s.lo.abs().max(s.hi.abs());
            // f16 output cannot hold a value beyond its range: unbounded there (check
            // matches saturated channels; max_error asked for the value).
            let hdr = DVec3::select(
                mag.cmplt(DVec3::splat(crate::knob_error::F16_MAX)),
                hdr_f16_error(mag, batches),
                DVec3::splat(f64::INFINITY),
            );
            match r.surface {
                Surface::Background => PixelLedger {
                    xy,
                    lo,
                    // The clear colour, stored in f32.
                    f32: bg * 2f64.powi(-24),
                    f64: bg * 2f64.powi(-24),
                    oct16: DVec3::ZERO,
                    oct8: DVec3::ZERO,
                    depth: DVec3::ZERO,
                    f16: DVec3::ZERO,
                    hdr,
                    magnitude: mag,
                },
                _ => PixelLedger {
                    xy,
                    lo,
                    // The tolerance at the interval's far end, and the inputs' rounding (the
                    // tolerance is fitted to well-conditioned pixels; near a singular light
                    // the rounding term is what f32 cannot reach).
                    f32: tol.bound(s)
                        + tol.rtol * (mag - s.value.abs()).max(DVec3::ZERO)
                        + s.knob.rounding32,
                    f64: f64_error(mag, s.pow_err, frame.lights.len()) + s.knob.rounding64,
                    oct16: s.knob.oct16,
                    oct8: s.knob.oct8,
                    depth: s.knob.depth,
                    f16: s.knob.f16,
                    hdr,
                    magnitude: mag,
                },
            }
        })
        .collect()
}

/// Where a ledger peaks ([`Candidate`]'s fields of the same names).
#[derive(Clone, Copy, Debug)]
struct Worst {
    share: f64,
    at: (u32, u32, usize),
    shares: [f64; 6],
    source_max: [f64; 6],
}

/// `E` at every pixel of `ledger` (its channels' lower ends).
fn limits(ledger: &[PixelLedger], e: MaxError) -> Vec<DVec3> {
    ledger
        .iter()
        .map(|p| DVec3::new(e.at(p.lo.x), e.at(p.lo.y), e.at(p.lo.z)))
        .collect()
}

/// The worst pixel of formats `f` with culling budget `budget` (`None`: no culling), `E`
/// being `limits` there.
fn worst(
    ledger: &[PixelLedger],
    limits: &[DVec3],
    f: &Knobs,
    budget: Option<LightBudget>,
) -> Worst {
    let mut w = Worst {
        share: 0.0,
        at: (0, 0, 0),
        shares: [0.0; 6],
        source_max: [0.0; 6],
    };
    for (p, limit) in ledger.iter().zip(limits) {
        for c in 0..3 {
            let cull = budget.map_or(0.0, |b| culling_term(b, p.magnitude[c]));
            let t = p.terms(f, cull, c).map(|x| x / limit[c]);
            for (m, x) in w.source_max.iter_mut().zip(&t) {
                *m = m.max(*x);
            }
            let share = t.iter().sum::<f64>();
            // NaN (a non-finite reference) counts as the worst.
            if share.is_nan() || share > w.share {
                (w.share, w.at, w.shares) = (share, (p.xy.0, p.xy.1, c), t);
            }
        }
    }
    w
}

/// The values a knob may take: `all`, or the scene's `value` where `key` was set explicitly.
fn allowed<T: Copy>(base: &RenderSettings, key: &str, value: T, all: &[T]) -> Vec<T> {
    if base.explicit.contains(key) {
        vec![value]
    } else {
        all.to_vec()
    }
}

/// Plan `scene` for `e` (the scene's own `max_error` is ignored here).
pub fn choose(
    ctx: &Context,
    scene: &Scene,
    e: MaxError,
    options: &PlanOptions<'_>,
) -> Result<Choice> {
    choose_each(ctx, scene, &[e], options)?
        .into_iter()
        .next()
        .unwrap_or_else(|| Err(Error::Invalid("max_error: nothing planned".into())))
}

/// Plan `scene` for each of `es`, sharing what does not depend on `E` (the ledger pass, the
/// cost model, the anchor frame). The outer error is one every plan would meet; the inner
/// ones are each `E`'s own (an `E` no configuration keeps is refused, the others planned).
pub fn choose_each(
    ctx: &Context,
    scene: &Scene,
    es: &[MaxError],
    options: &PlanOptions<'_>,
) -> Result<Vec<Result<Choice>>> {
    let t0 = std::time::Instant::now();
    let shared = Shared::new(ctx, scene, es, options)?;
    let shared_ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok(es
        .iter()
        .map(|&e| {
            let t = std::time::Instant::now();
            let mut c = shared.choose(ctx, e)?;
            c.planning_ms = shared_ms + t.elapsed().as_secs_f64() * 1e3;
            Ok(c)
        })
        .collect())
}

/// The ledger pass over `frame`: every model any candidate needs, with what the inputs' own
/// rounding may move each value by; the reference method's name and the lit pixels.
fn ledger(
    ctx: &Context,
    frame: &Frame,
    es: &[MaxError],
    options: &PlanOptions<'_>,
) -> (Vec<PixelLedger>, &'static str, f64) {
    let (w, h) = (frame.width, frame.height);
    let d = Knobs::default();
    let lossy = [
        Knobs {
            normals: Normals::Oct16,
            ..d
        },
        Knobs {
            normals: Normals::Oct8,
            ..d
        },
        Knobs {
            positions: Positions::Depth,
            ..d
        },
        Knobs {
            precision: Precision::F16,
            ..d
        },
    ];
    let mut settings = CheckSettings::for_frame(frame);
    settings.needs = lossy.iter().fold(Needs::NONE, |n, k| {
        n.union(&needs_for(k, &frame.projection, w, h))
    });
    // And what the inputs' own rounding may move each value by, in f32 and f64.
    settings.needs.rounding = true;
    let held = frame.lights.iter().filter(|l| in_tree(l)).count() as f64;
    // The tree may widen the exact value's interval by a quarter of the smallest E: the
    // ledger is evaluated at the interval's ends, so a wider one only costs budget.
    let (a, r) = es
        .iter()
        .map(|e| e.envelope())
        .fold((f64::INFINITY, f64::INFINITY), |(a, r), (ea, er)| {
            (a.min(ea), r.min(er))
        });
    let method = if held * (w as f64 * h as f64) > AUTO_TREE_WORK && a.is_finite() {
        Method::Tree(Budget {
            rel: r / 4.0,
            abs: a / 4.0,
        })
    } else {
        Method::Exact
    };
    let reference = reference_with(frame, &settings, method, options.progress, None);
    let plan = crate::plan::Plan::for_frame(frame);
    let batches = plan.light_batches(ctx, frame).count;
    let ledger = ledger_pass(frame, &reference, &settings, batches);
    let lit = reference
        .pixels
        .iter()
        .filter(|p| matches!(p.surface, Surface::Fragment { .. }))
        .count() as f64;
    (ledger, reference.method.name(), lit)
}

/// Every format choice the knobs allow and its bytes per pixel (the plan depends on the
/// precision alone: f64 lighting may leave the colour attachment out).
fn format_choices(
    frame: &Frame,
    knobs: &Knobs,
    precisions: &[Precision],
    normals: &[Normals],
    positions: &[Positions],
    hdrs: &[Hdr],
) -> Vec<(Knobs, f64)> {
    let mut formats = Vec::new();
    for &precision in precisions {
        let mut f = frame.clone();
        f.knobs.precision = precision;
        let plan = crate::plan::Plan::for_frame(&f);
        for &n in normals {
            for &p in positions {
                for &hd in hdrs {
                    let k = Knobs {
                        precision,
                        normals: n,
                        positions: p,
                        hdr: hd,
                        ..*knobs
                    };
                    let bytes = plan.gbuffer_bytes_per_pixel(&k) as f64 + output_bytes(hd);
                    formats.push((k, bytes));
                }
            }
        }
    }
    formats
}

/// What every `E`'s plan of one scene shares.
struct Shared<'s> {
    scene: &'s Scene,
    frame: Frame,
    ledger: Vec<PixelLedger>,
    reference: &'static str,
    lit: f64,
    stage: Option<Stage<'s>>,
    model: CostModel,
    source: Source,
    anchor: Anchor,
    /// Every format choice the explicit knobs allow, and its bytes per pixel.
    formats: Vec<(Knobs, f64)>,
    pows: Vec<crate::settings::PowMode>,
    tiles: Vec<u32>,
    explicit_knobs: Vec<String>,
    budget_explicit: bool,
    culling_explicit: bool,
}

impl<'s> Shared<'s> {
    fn new(
        ctx: &Context,
        scene: &'s Scene,
        es: &[MaxError],
        options: &PlanOptions<'s>,
    ) -> Result<Shared<'s>> {
        scene.validate("scene")?;
        let base = &scene.render;
        // The planner renders candidate knobs: the scene's max_error is what it plans for.
        let frame = Frame::new(scene).with_knobs_as_given();

        // Which values each knob may take: the device's precisions; one value where set
        // explicitly.
        let supported: Vec<Precision> = [Precision::F32, Precision::F16, Precision::F64]
            .into_iter()
            .filter(|p| match p {
                Precision::F32 => true,
                Precision::F16 => ctx.float16,
                Precision::F64 => ctx.float64,
            })
            .collect();
        let k = &base.knobs;
        let precisions = allowed(base, "precision", k.precision, &supported);
        let normals = allowed(
            base,
            "normals",
            k.normals,
            &[Normals::F32, Normals::Oct16, Normals::Oct8],
        );
        let positions = allowed(
            base,
            "positions",
            k.positions,
            &[Positions::Stored, Positions::Depth],
        );
        let hdrs = allowed(base, "hdr", k.hdr, &[Hdr::F32, Hdr::F16]);
        let budget_explicit = ["light_error", "light_error_relative", "light_cutoff"]
            .iter()
            .any(|key| base.explicit.contains(key));
        let culling_explicit = base.explicit.contains("culling") && base.culling != Culling::Auto;
        let explicit_knobs: Vec<String> = KNOBS
            .iter()
            .filter(|k| base.explicit.contains(k.name) && k.get(base) != "-")
            .map(|k| format!("{}={}", k.name, k.get(base)))
            .collect();

        let (ledger, reference, lit) = ledger(ctx, &frame, es, options);
        let calibrating = |done: u64, total: u64| {
            if let Some(f) = options.stage {
                f("calibrating the cost model (once per device)", done, total);
            }
        };
        let (model, source) = CostModel::for_device_with(
            ctx,
            options.cache.as_deref(),
            options.recalibrate,
            Some(&calibrating),
        )?;
        let tiles = allowed(base, "tile", k.tile, &TILES);
        if let Some(f) = options.stage {
            f("measuring the scene's own frame (the anchor)", 0, 1);
        }
        let anchor = anchor(ctx, scene, &model, &tiles)?;

        let formats = format_choices(
            &frame,
            &base.knobs,
            &precisions,
            &normals,
            &positions,
            &hdrs,
        );
        Ok(Shared {
            scene,
            frame,
            ledger,
            reference,
            lit,
            stage: options.stage,
            model,
            source,
            anchor,
            formats,
            pows: allowed(base, "pow", k.pow, &POWS),
            tiles,
            explicit_knobs,
            budget_explicit,
            culling_explicit,
        })
    }

    /// The plan for `e`: every candidate's predicted time and ledger, then the ranking.
    fn choose(&self, ctx: &Context, e: MaxError) -> Result<Choice> {
        let base = &self.scene.render;
        let round = Round::new(self, e);
        // Brute force is a candidate unless culling was asked for; culling unless it was
        // ruled out.
        let brute_ok = !self.culling_explicit || base.culling == Culling::None;
        let cull_ok = base.culling != Culling::None || !self.culling_explicit;
        let mut candidates: Vec<Candidate> = Vec::new();
        if brute_ok {
            round.brute_force(&mut candidates);
        }
        let probe = match cull_ok && round.lights > 0.0 {
            true => round.culled(ctx, brute_ok, &mut candidates)?,
            false => None,
        };
        if candidates.is_empty() {
            return Err(Error::Invalid(
                "max_error: no configuration can run here (the explicit knobs leave none)".into(),
            ));
        }
        self.rank(e, candidates, probe)
    }

    /// The choice among `candidates`: the fastest that keeps `e` (noise-aware, [`select`]),
    /// the runners-up with why each lost, or the refusal.
    fn rank(
        &self,
        e: MaxError,
        candidates: Vec<Candidate>,
        probe: Option<Probe>,
    ) -> Result<Choice> {
        let ledger = &self.ledger;
        let by_time =
            |x: &Candidate, y: &Candidate| x.predicted.total_ms.total_cmp(&y.predicted.total_ms);
        let mut keeping: Vec<&Candidate> = candidates.iter().filter(|c| c.keeps).collect();
        keeping.sort_by(|x, y| by_time(x, y));
        // The chosen one first, then the others within noise of the fastest, then the rest
        // by time.
        let (first, near) = select(&keeping);
        let within_noise: Vec<String> = near.iter().map(|&i| keeping[i].label.clone()).collect();
        // (None keep E: nothing is ordered, and the refusal or the explicit knobs follow.)
        let mut order: Vec<usize> = Vec::new();
        if !keeping.is_empty() {
            order.push(first);
            order.extend(near.iter().copied().filter(|&i| i != first));
        }
        let rest: Vec<usize> = (0..keeping.len()).filter(|i| !order.contains(i)).collect();
        order.extend(rest);
        let keeping: Vec<&Candidate> = order.into_iter().map(|i| keeping[i]).collect();
        let (chosen, kept) = match keeping.first() {
            Some(c) => ((*c).clone(), true),
            None => {
                let best = candidates
                    .iter()
                    .min_by(|x, y| x.share.total_cmp(&y.share))
                    .cloned()
                    .ok_or_else(|| Error::Invalid("max_error: no candidate".into()))?;
                if self.explicit_knobs.is_empty() {
                    return Err(refusal(e, &best, ledger));
                }
                // The explicit knobs win: the most accurate configuration they allow.
                (best, false)
            }
        };
        let mut rejected: Vec<(Candidate, String)> = Vec::new();
        for c in keeping.iter().skip(1).take(4) {
            let why = match within_noise.contains(&c.label) {
                true => format!(
                    "within noise of the chosen one ({:.2} ms predicted, +-{:.0}%; {} \
                     changed knob(s), {:.3} x E): not chosen on time alone",
                    c.predicted.total_ms,
                    100.0 * c.noise,
                    c.changes,
                    c.share
                ),
                false => format!(
                    "slower: {:.2} ms predicted ({:+.0}% beyond the noise of +-{:.0}%), {:.3} x E",
                    c.predicted.total_ms,
                    100.0 * (c.predicted.total_ms / chosen.predicted.total_ms - 1.0),
                    100.0 * c.noise,
                    c.share
                ),
            };
            rejected.push(((*c).clone(), why));
        }
        let mut breaking: Vec<&Candidate> = candidates.iter().filter(|c| !c.keeps).collect();
        breaking.sort_by(|x, y| by_time(x, y));
        for c in breaking.iter().take(3) {
            if c.predicted.total_ms < chosen.predicted.total_ms || rejected.len() < 2 {
                rejected.push(((*c).clone(), format!("breaks E: {}", spent(c))));
            }
        }
        Ok(Choice {
            max_error: e,
            chosen,
            rejected,
            within_noise,
            kept,
            explicit: self.explicit_knobs.clone(),
            cost_model: self.source.clone(),
            model_spread: self.model.spread,
            probe,
            anchor: self.anchor,
            reference: self.reference,
            pixels: ledger.len() as u64,
            planning_ms: 0.0,
            candidates: candidates.len(),
        })
    }
}

/// One `E`'s planning: the limits its ledger is read against and what its candidates share.
struct Round<'a, 's> {
    shared: &'a Shared<'s>,
    limits: Vec<DVec3>,
    /// `E`'s absolute and relative envelope ([`MaxError::envelope`]).
    envelope: (f64, f64),
    /// Every format choice, its ledger without culling and its bytes per pixel.
    formats: Vec<(Knobs, Worst, f64)>,
    lights: f64,
    /// `auto` resolving to brute force here is the scene's own culling, not a change.
    auto_brute: bool,
}

impl<'a, 's> Round<'a, 's> {
    fn new(shared: &'a Shared<'s>, e: MaxError) -> Round<'a, 's> {
        let limits = limits(&shared.ledger, e);
        let formats = shared
            .formats
            .iter()
            .map(|&(k, bytes)| (k, worst(&shared.ledger, &limits, &k, None), bytes))
            .collect();
        let frame = &shared.frame;
        Round {
            shared,
            limits,
            envelope: e.envelope(),
            formats,
            lights: frame.non_ambient_lights() as f64,
            auto_brute: shared.scene.render.culling == Culling::Auto
                && crate::plan::culling::auto_choice(frame) == Culling::None,
        }
    }

    /// The frame's work at `bytes` per pixel, scaled by what the anchor measured.
    fn work(&self, bytes: f64) -> Workload {
        let (frame, anchor) = (&self.shared.frame, &self.shared.anchor);
        Workload {
            scale_gbuffer: anchor.scale_gbuffer,
            scale_lighting: anchor.scale_lighting,
            tile_scale: anchor.tile_scale,
            ..Workload::new(
                frame.width as f64 * frame.height as f64,
                self.shared.lit,
                self.lights,
                bytes,
            )
        }
    }

    /// What every prediction rests on was measured: the calibration, the anchor, and (for
    /// culled candidates) the probe; their spreads widen the model's own resolution.
    fn noise(&self, probe_spread: f64) -> f64 {
        NOISE + self.shared.model.spread + self.shared.anchor.spread + probe_spread
    }

    fn candidate(
        &self,
        knobs: Knobs,
        culling: Culling,
        light_budget: LightBudget,
        predicted: Prediction,
        wst: &Worst,
        noise: f64,
    ) -> Candidate {
        let base = &self.shared.scene.render;
        let culling = match (culling, self.auto_brute) {
            (Culling::None, true) => Culling::Auto,
            (c, _) => c,
        };
        let mut s = base.clone();
        (s.knobs, s.culling, s.light_budget) = (knobs, culling, light_budget);
        let changed = crate::settings::changed(base, &s);
        Candidate {
            knobs,
            culling,
            light_budget,
            label: if changed.is_empty() {
                "the scene's own knobs".into()
            } else {
                changed.join(" ")
            },
            predicted,
            share: wst.share,
            worst: wst.at,
            shares: wst.shares,
            source_max: wst.source_max,
            keeps: wst.share <= 1.0,
            changes: changed.len(),
            noise,
        }
    }

    /// Every brute-force candidate: each format choice, `pow` and tile size.
    fn brute_force(&self, out: &mut Vec<Candidate>) {
        let base = &self.shared.scene.render;
        for (f, wst, bytes) in &self.formats {
            for &pow in &self.shared.pows {
                for &tile in &self.shared.tiles {
                    let cfg = Config {
                        precision: f.precision,
                        pow,
                        tile,
                        culled: false,
                    };
                    if let Some(pred) = self.shared.model.predict(&cfg, &self.work(*bytes)) {
                        let k = Knobs { pow, tile, ..*f };
                        let c = self.candidate(
                            k,
                            Culling::None,
                            base.light_budget,
                            pred,
                            wst,
                            self.noise(0.0),
                        );
                        out.push(c);
                    }
                }
            }
        }
    }

    /// The light budget culling gets: the scene's where explicit, else what the format's
    /// ledger leaves of `E` less the margin (`None`: it leaves nothing).
    fn cull_budget(&self, wst: &Worst) -> Option<LightBudget> {
        let (a, r) = self.envelope;
        if self.shared.budget_explicit {
            Some(self.shared.scene.render.light_budget)
        } else if wst.share < 1.0 {
            let s = (1.0 - wst.share) * (1.0 - MARGIN);
            Some(if r > 0.0 {
                LightBudget::Relative(s * a, s * r)
            } else {
                LightBudget::Error(s * a)
            })
        } else {
            None
        }
    }

    /// Culling: the f32 or f16 formats that leave it the largest share (the far field needs
    /// one of them), probed once on the frame itself where its pass could pay; its
    /// candidates go to `out`.
    fn culled(
        &self,
        ctx: &Context,
        brute_ok: bool,
        out: &mut Vec<Candidate>,
    ) -> Result<Option<Probe>> {
        let shared = self.shared;
        let base = &shared.scene.render;
        let cull_mode = if shared.culling_explicit && base.culling != Culling::None {
            base.culling
        } else {
            Culling::Tiled
        };
        let Some((f, wst, bytes)) = self
            .formats
            .iter()
            .filter(|(f, ..)| f.precision != Precision::F64 || shared.culling_explicit)
            .min_by(|x, y| x.1.share.total_cmp(&y.1.share))
        else {
            return Ok(None);
        };
        let Some(budget) = self.cull_budget(wst) else {
            return Ok(None);
        };
        let best_brute = out
            .iter()
            .filter(|c| c.keeps)
            .map(|c| c.predicted.total_ms)
            .fold(f64::INFINITY, f64::min);
        let mut f_frame = shared.frame.clone();
        f_frame.culling = cull_mode;
        f_frame.light_budget = budget;
        f_frame.knobs = Knobs {
            pow: base.knobs.pow,
            tile: base.knobs.tile,
            ..*f
        };
        let culled = |pow| Config {
            precision: f.precision,
            pow,
            tile: base.knobs.tile,
            culled: true,
        };
        let tiles = crate::plan::culling::cull_plan(&f_frame).map_or(0, |c| c.tiles());
        let cull_work = Workload {
            tiles: tiles as f64,
            ..self.work(*bytes)
        };
        let pass = shared
            .model
            .predict(&culled(base.knobs.pow), &cull_work)
            .map_or(0.0, |p| p.cull_ms);
        // The culling pass alone costs more than the fastest brute-force frame: skip it.
        if pass >= best_brute && brute_ok {
            return Ok(None);
        }
        if let Some(f) = shared.stage {
            f("probing culling on the scene's frame", 0, 1);
        }
        let (out_frame, probe_spread) = probe(ctx, &f_frame)?;
        let kept = mean_kept(&out_frame);
        let cull_ms = out_frame.timings.as_ref().map_or(pass, |t| t.cull_ms);
        let probe = Probe {
            light_error: budget.absolute().unwrap_or(f64::NAN),
            light_error_relative: budget.relative(),
            lights_per_pixel_mean: kept,
            measured_ms: out_frame
                .timings
                .as_ref()
                .map_or(f64::NAN, |t| t.image_ms()),
            spread: probe_spread,
        };
        let cull_wst = worst(&shared.ledger, &self.limits, f, Some(budget));
        for &pow in &shared.pows {
            let k = Knobs {
                pow,
                tile: base.knobs.tile,
                ..*f
            };
            let work = Workload { kept, ..cull_work };
            if let Some(mut pred) = shared.model.predict(&culled(pow), &work) {
                // The probe measured this very culling pass.
                pred.total_ms += cull_ms - pred.cull_ms;
                pred.cull_ms = cull_ms;
                out.push(self.candidate(
                    k,
                    cull_mode,
                    budget,
                    pred,
                    &cull_wst,
                    self.noise(probe_spread),
                ));
            }
        }
        Ok(Some(probe))
    }
}

/// `frame` rendered once to compile, then timed until steady: the fastest frame and the
/// timings' relative spread.
fn probe(ctx: &Context, frame: &Frame) -> Result<(RenderOutput, f64)> {
    let mut rd = Renderer::new(ctx)?;
    let probed = (|| {
        rd.render_frame(ctx, frame, &RenderOptions::default())?;
        let (mut best, spread) = fastest_rounds(
            1,
            |_| rd.render_frame(ctx, frame, &RenderOptions::default()),
            |out| out.timings.as_ref().map_or(0.0, |t| t.image_ms()),
            |_| {},
        )?;
        Ok::<_, Error>((best.swap_remove(0), spread))
    })();
    rd.destroy(ctx);
    probed
}

/// The noise-aware choice among `keeping` (the candidates that keep `E`, fastest first):
/// each predicted time is a band of its relative noise; every candidate whose band reaches
/// the fastest's is within noise of it, and of those the one that changes the fewest knobs
/// wins, then the smaller ledger, then the label (never the timing noise). Returns the
/// chosen index and the indices within noise (the chosen included; empty input: `(0, [])`).
pub fn select(keeping: &[&Candidate]) -> (usize, Vec<usize>) {
    let Some(fastest) = keeping
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.predicted.total_ms.total_cmp(&b.1.predicted.total_ms))
    else {
        return (0, Vec::new());
    };
    let top = fastest.1.predicted.total_ms * (1.0 + fastest.1.noise);
    let near: Vec<usize> = keeping
        .iter()
        .enumerate()
        .filter(|(_, c)| c.predicted.total_ms * (1.0 - c.noise) <= top)
        .map(|(i, _)| i)
        .collect();
    let chosen = near
        .iter()
        .copied()
        .min_by(|&a, &b| {
            let (x, y) = (keeping[a], keeping[b]);
            x.changes
                .cmp(&y.changes)
                .then(x.share.total_cmp(&y.share))
                .then(x.label.cmp(&y.label))
        })
        .unwrap_or(fastest.0);
    (chosen, near)
}

/// What planning a scene for one `E` did, measured: the plan's claim against the frame it
/// chose, as `check` measures it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Audit {
    pub max_error: String,
    /// The chosen configuration's label (`None`: refused).
    pub chosen: Option<String>,
    /// Why no configuration was chosen.
    pub refused: Option<String>,
    /// The plan's claim: its ledger keeps `E` (false where explicit knobs spend more).
    pub kept: bool,
    /// The ledger's largest share of `E`, and the measured one (largest error over `E` at
    /// any compared pixel and channel).
    pub planned_share: f64,
    pub measured_share: f64,
    pub worst_pixel: (u32, u32),
    /// Whether `check` passed the planned frame (every pixel within its ledger, and `E`).
    pub check_passed: bool,
}

impl Audit {
    /// The plan said it keeps `E` and the frame does not: the one outcome that must never
    /// happen. (A refusal, or explicit knobs that spend more, is the plan telling the truth.)
    pub fn violated(&self) -> bool {
        use std::cmp::Ordering::{Equal, Less};
        // NaN (nothing measured) counts as violated.
        self.kept && !matches!(self.measured_share.partial_cmp(&1.0), Some(Less | Equal))
    }
}

/// Plan `scene` for each of `es`, render each choice and measure it against its `E`
/// (`stress --max-error`, and the tests that hold "never violated").
pub fn audit(
    ctx: &Context,
    scene: &Scene,
    es: &[MaxError],
    options: &PlanOptions<'_>,
) -> Result<Vec<Audit>> {
    let choices = choose_each(ctx, scene, es, options)?;
    let mut out = Vec::with_capacity(es.len());
    // Every choice renders the one scene: one f64 reference for all of them.
    let mut checker = crate::check::Checker::default();
    for (&e, choice) in es.iter().zip(choices) {
        let mut a = Audit {
            max_error: e.name(),
            chosen: None,
            refused: None,
            kept: false,
            planned_share: f64::NAN,
            measured_share: f64::NAN,
            worst_pixel: (0, 0),
            check_passed: false,
        };
        match choice {
            Ok(c) => {
                let mut planned = c.apply(scene);
                planned.render.max_error = Some(e);
                let report =
                    checker.check(ctx, &planned, &crate::check::CheckOptions::default())?;
                let m = report
                    .max_error
                    .ok_or_else(|| Error::Invalid("check measured no max_error".into()))?;
                a.chosen = Some(c.chosen.label.clone());
                a.kept = c.kept;
                a.planned_share = c.chosen.share;
                a.measured_share = m.measured_share_max;
                a.worst_pixel = m.worst_pixel;
                a.check_passed = report.pass;
            }
            Err(Error::Invalid(m)) => a.refused = Some(m),
            Err(err) => return Err(err),
        }
        out.push(a);
    }
    Ok(out)
}

/// Where a candidate's ledger peaks, in words.
fn spent(c: &Candidate) -> String {
    let (i, s) = c
        .shares
        .iter()
        .enumerate()
        .max_by(|x, y| x.1.total_cmp(y.1))
        .unwrap_or((0, &0.0));
    format!(
        "{:.3} x E at pixel ({}, {}) channel {}, {} {:.3} x E",
        c.share,
        c.worst.0,
        c.worst.1,
        ["r", "g", "b"][c.worst.2],
        SOURCES[i],
        s
    )
}

/// The refusal of an `E` no configuration keeps: the smallest that one does.
fn refusal(e: MaxError, best: &Candidate, ledger: &[PixelLedger]) -> Error {
    let what = match e {
        MaxError::Radiance(_) => {
            // The most accurate configuration's largest ledger, in radiance.
            let f = &best.knobs;
            let most = ledger
                .iter()
                .flat_map(|p| (0..3).map(move |c| p.terms(f, 0.0, c).iter().sum::<f64>()))
                .fold(0.0f64, f64::max);
            format!(
                "the smallest error any configuration keeps here is {most:.3e} ({})",
                best.label
            )
        }
        MaxError::Srgb(_) => format!(
            "the most accurate configuration ({}) spends {}",
            best.label,
            spent(best)
        ),
    };
    Error::Invalid(format!(
        "max_error {}: cannot be kept on this device: {what}",
        e.name()
    ))
}

impl Choice {
    /// `scene` with the chosen knobs (its `max_error` cleared: the frame is planned).
    pub fn apply(&self, scene: &Scene) -> Scene {
        let mut s = scene.clone();
        s.render.knobs = self.chosen.knobs;
        s.render.culling = self.chosen.culling;
        s.render.light_budget = self.chosen.light_budget;
        s.render.max_error_planned = true;
        s
    }

    /// The report `plan` prints.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let c = &self.chosen;
        let _ = writeln!(s, "max_error = {}", self.max_error.name());
        let _ = writeln!(
            s,
            "chosen: {} ({} of {} candidates; {})",
            c.label,
            match (self.kept, self.within_noise.len() > 1) {
                (true, false) => "the fastest that keeps it",
                (true, true) =>
                    "of those that keep it and are within noise of the fastest, the fewest changes",
                (false, _) => "NOT kept: explicit knobs",
            },
            self.candidates,
            if self.kept {
                "predicted"
            } else {
                "the most accurate they allow"
            }
        );
        if self.within_noise.len() > 1 {
            let others: Vec<&str> = self
                .within_noise
                .iter()
                .filter(|l| **l != c.label)
                .map(String::as_str)
                .collect();
            let _ = writeln!(
                s,
                "within noise: {} other candidate(s) predicted within +-{:.0}% of the fastest \
                 ({}{}); of those, the one that changes the fewest knobs ({}) was chosen",
                others.len(),
                100.0 * c.noise,
                others
                    .iter()
                    .take(3)
                    .copied()
                    .collect::<Vec<_>>()
                    .join("; "),
                if others.len() > 3 { "; ..." } else { "" },
                c.changes
            );
        }
        let p = &c.predicted;
        let _ = writeln!(
            s,
            "predicted GPU time: {:.2} ms +-{:.0}% (G-buffer {:.2}, culling {:.2}, lighting {:.2}); cost model: {} (spread {:.1}%)",
            p.total_ms,
            100.0 * c.noise,
            p.gbuffer_ms,
            p.cull_ms,
            p.lighting_ms,
            self.cost_model.describe(),
            100.0 * self.model_spread
        );
        let an = &self.anchor;
        let _ = writeln!(
            s,
            "anchor: the scene with {} of its lights measured G-buffer {:.2} ms, lighting {:.2} ms (spread {:.1}%): {:.2} x and {:.2} x the calibration plane's costs",
            an.lights, an.measured_gbuffer_ms, an.measured_lighting_ms, 100.0 * an.spread, an.scale_gbuffer, an.scale_lighting
        );
        let tiles: Vec<String> = TILES
            .iter()
            .zip(an.measured_tile_ms)
            .filter(|(_, m)| *m > 0.0)
            .map(|(t, m)| format!("tile {t} {m:.2} ms"))
            .collect();
        if tiles.len() > 1 {
            let _ = writeln!(s, "anchor lighting by tile: {}", tiles.join(", "));
        }
        if let Some(pr) = &self.probe {
            let _ = writeln!(
                s,
                "culling probe: budget {} (relative {}), {:.1} lights per pixel, measured {:.2} ms (spread {:.1}%)",
                crate::math::plain_digits(pr.light_error, 3),
                crate::math::plain_digits(pr.light_error_relative, 3),
                pr.lights_per_pixel_mean,
                pr.measured_ms,
                100.0 * pr.spread
            );
        }
        let _ = writeln!(
            s,
            "ledger ({} pixels, {} reference): worst pixel ({}, {}) channel {} spends {:.3} x E",
            self.pixels,
            self.reference,
            c.worst.0,
            c.worst.1,
            ["r", "g", "b"][c.worst.2],
            c.share
        );
        for (k, name) in SOURCES.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {name:<10} {:>9} x E there, at most {} x E anywhere",
                crate::math::plain_digits(c.shares[k], 4),
                crate::math::plain_digits(c.source_max[k], 4)
            );
        }
        if !self.explicit.is_empty() {
            let _ = writeln!(s, "kept as set explicitly: {}", self.explicit.join(" "));
        }
        if !self.rejected.is_empty() {
            let _ = writeln!(s, "rejected:");
            for (r, why) in &self.rejected {
                let _ = writeln!(s, "  {}: {why}", r.label);
            }
        }
        let _ = writeln!(s, "planning took {:.0} ms", self.planning_ms);
        s
    }

    pub fn to_json(&self) -> serde_json::Value {
        let cand = |c: &Candidate| {
            let shares: serde_json::Map<String, serde_json::Value> = SOURCES
                .iter()
                .enumerate()
                .map(|(k, n)| {
                    (
                        n.to_string(),
                        json!({"at_worst": crate::metrics::json_number(c.shares[k]), "max": crate::metrics::json_number(c.source_max[k])}),
                    )
                })
                .collect();
            json!({
                "label": c.label,
                "knobs": c.knobs,
                "culling": c.culling.name(),
                "light_budget": c.light_budget,
                "predicted": c.predicted,
                "share": crate::metrics::json_number(c.share),
                "worst_pixel": [c.worst.0, c.worst.1],
                "worst_channel": c.worst.2,
                "ledger": shares,
                "keeps": c.keeps,
                "changes": c.changes,
                "noise": crate::metrics::json_number(c.noise),
            })
        };
        json!({
            "max_error": self.max_error.name(),
            "chosen": cand(&self.chosen),
            "kept": self.kept,
            "explicit": self.explicit,
            "within_noise": self.within_noise,
            "cost_model_spread": crate::metrics::json_number(self.model_spread),
            "rejected": self.rejected.iter().map(|(c, why)| {
                let mut v = cand(c);
                v["why"] = json!(why);
                v
            }).collect::<Vec<_>>(),
            "cost_model": self.cost_model.describe(),
            "probe": self.probe,
            "anchor": self.anchor,
            "reference": self.reference,
            "pixels": self.pixels,
            "candidates": self.candidates,
            "planning_ms": self.planning_ms,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn candidate(label: &str, ms: f64, changes: usize, share: f64) -> Candidate {
        Candidate {
            knobs: Knobs::default(),
            culling: Culling::None,
            light_budget: LightBudget::default(),
            label: label.into(),
            predicted: Prediction {
                total_ms: ms,
                ..Default::default()
            },
            share,
            worst: (0, 0, 0),
            shares: [0.0; 6],
            source_max: [0.0; 6],
            keeps: true,
            changes,
            noise: NOISE,
        }
    }

    /// Timing noise inside the band never changes the choice; a win beyond it does.
    #[test]
    fn the_choice_does_not_follow_noise() {
        let mut rng = crate::rng::SeededRng::new(7);
        for _ in 0..500 {
            // The scene's own knobs and two others, all truly 10 ms, measured with up to 8%
            // noise each way (inside the 10% band).
            let mut jitter = || 10.0 * (1.0 + 0.08 * (2.0 * rng.unit() - 1.0));
            let own = candidate("the scene's own knobs", jitter(), 0, 0.5);
            let tile = candidate("tile=16", jitter(), 1, 0.5);
            let both = candidate("normals=oct16 tile=16", jitter(), 2, 0.9);
            let keeping = [&tile, &both, &own];
            let (chosen, near) = select(&keeping);
            assert_eq!(keeping[chosen].label, "the scene's own knobs");
            assert_eq!(near.len(), 3);
        }
        // Clearly faster (bands apart): the faster wins, whatever it changes.
        let own = candidate("the scene's own knobs", 10.0, 0, 0.5);
        let culled = candidate("culling=tiled light_error=0.01", 5.0, 2, 0.9);
        let (chosen, near) = select(&[&own, &culled]);
        assert_eq!(chosen, 1);
        assert_eq!(near, vec![1]);
        // Equal changes within noise: the smaller ledger, then the label.
        let a = candidate("hdr=f16", 10.0, 1, 0.7);
        let b = candidate("tile=16", 9.5, 1, 0.3);
        assert_eq!(select(&[&a, &b]).0, 1);
        assert_eq!(select(&[]), (0, vec![]));
    }

    #[test]
    fn a_relative_culling_budget_stays_under_the_envelope() {
        for e in [
            MaxError::Srgb(8),
            MaxError::Srgb(16),
            MaxError::Radiance(1e-3),
        ] {
            let (a, r) = e.envelope();
            for k in 0..2000 {
                let v = 1e-6 * 1.01f64.powi(k);
                assert!(e.at(v) >= a.max(r * v) * (1.0 - 1e-12), "{e:?} at {v}");
                assert!(culling_term(LightBudget::Relative(a, r), v) <= e.at(v) * (1.0 + 1e-12));
            }
        }
    }
}
