//! `sweep`: error against run time for the accuracy/speed knobs ([`crate::settings`]).
//!
//! Every configuration (a setting of the knobs) is rendered `repeats` times through one
//! [`Renderer`] and compared, with `check`'s own comparison ([`crate::check::compare_to`]),
//! against one f64 reference computed once for the scene (the knobs do not change the exact
//! image, only how closely the GPU reaches it). A row's error is therefore exactly what
//! `check --json` reports for the same settings (tests/sweep.rs asserts it).
//!
//! Time is the GPU time of the passes that make the image: G-buffer, culling and lighting
//! (upload and readback are the host's transfers, not the renderer's cost), from timestamps.
//! Each configuration is first rendered once untimed and compared (so llvmpipe's compilation
//! at the first dispatch stays out of the timing), then timed `repeats` times in rounds over
//! all configurations (a slow spell of a shared machine spreads over every row). A row is Pareto-optimal when no other row is
//! at least as fast and at least as accurate (max abs error) and strictly better in one.
//!
//! With `max_errors` (`sweep --max-error 1/64,8bit`), the planner ([`crate::tools::max_error`])
//! chooses a configuration for each `E` first; each choice is a row (or marks the row it
//! equals), every row is measured against every `E` (its `share_E` column: the largest
//! measured error over `E`, <= 1 meets it), and [`Pick`] holds each choice against the
//! fastest row that measurably meets its `E`: whether the plan lands on the measured front.
//!
//! The CSV and JSON columns are [`columns`] (docs/knobs.md documents each), then one
//! `share_E` per `E` asked, then `error`.

use std::path::{Path, PathBuf};

use serde_json::json;

use crate::check::{compare_to, measured_against, reference_for, sample_mask, CheckSettings};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::metrics::json_number as finite;
pub use crate::metrics::Spread;
use crate::renderer::RenderOptions;
use crate::renderer::Renderer;
use crate::scene::{Culling, RenderSettings, Scene};
use crate::settings::{knob, MaxError, Setting, KNOBS};
use crate::tools::max_error::{choose_each, PlanOptions};
use crate::vk::Context;

/// Progress: (configurations done, configurations in all, what runs now).
pub type Progress<'a> = &'a (dyn Fn(usize, usize, &str) + Sync);

/// How to sweep.
pub struct SweepOptions<'a> {
    /// `KNOB=V1,V2,...` lists: their cross product is swept. Empty: the default sweep (each
    /// knob through its `sweep` values alone, the others at the scene's; see [`configurations`]).
    pub sets: Vec<String>,
    /// Timed renders per configuration (the median and spread are reported).
    pub repeats: u32,
    /// Compare only this many seeded lit pixels (as `check --sample`); `None`: every pixel.
    pub sample: Option<u32>,
    /// Plan each of these first ([`crate::tools::max_error`]): their choices are rows.
    pub max_errors: Vec<MaxError>,
    /// The planner's cost-model cache and whether to calibrate again (with `max_errors`).
    pub cache: Option<PathBuf>,
    pub recalibrate: bool,
    pub progress: Option<Progress<'a>>,
}

/// What `max_error = E` chose, held against the rows' measurements.
#[derive(Clone, Debug)]
pub struct Pick {
    pub asked: MaxError,
    /// The row of the chosen configuration (`None`: refused, see `refused`).
    pub row: Option<usize>,
    /// The planner's own verdict: its ledger keeps `E` (false only for explicit knobs).
    pub kept: bool,
    pub predicted_ms: f64,
    /// Why no configuration was chosen (an `E` below what any configuration keeps).
    pub refused: Option<String>,
    /// The fastest row (median GPU time) whose measured error meets `E` at every compared
    /// pixel.
    pub fastest_meeting: Option<usize>,
    /// The chosen row's median time over that row's, and the tolerance it is held to: 15%
    /// or the larger relative spread (max - min over median) of the two rows.
    pub ratio: f64,
    pub tolerance: f64,
    /// Where the plot draws `E`: [`MaxError::at`] the brightest compared exact value, at
    /// most 1 (for a radiance `E`, `E` itself; for `8bit`, its loosest bound on screen).
    pub level: f64,
}

impl Pick {
    /// Whether the chosen row's time is within the tolerance of the fastest that meets `E`.
    pub fn on_front(&self) -> bool {
        self.ratio <= 1.0 + self.tolerance
    }

    fn to_json(&self, rows: &[SweepRow]) -> serde_json::Value {
        let label = |r: Option<usize>| r.map(|i| rows[i].label.clone());
        json!({
            "max_error": self.asked.name(),
            "row": self.row,
            "label": label(self.row),
            "kept": self.kept,
            "predicted_ms": finite(self.predicted_ms),
            "measured_ms": finite(self.row.map_or(f64::NAN, |i| rows[i].gpu_ms.median)),
            "measured_share": finite(self.row.map_or(f64::NAN, |i| rows[i].share(self.asked))),
            "fastest_meeting": self.fastest_meeting,
            "fastest_meeting_label": label(self.fastest_meeting),
            "fastest_meeting_ms": finite(self.fastest_meeting.map_or(f64::NAN, |i| rows[i].gpu_ms.median)),
            "ratio": finite(self.ratio),
            "tolerance": finite(self.tolerance),
            "on_front": self.on_front(),
            "level": finite(self.level),
            "refused": self.refused,
        })
    }
}

/// One configuration's measurements.
#[derive(Clone, Debug, Default)]
pub struct SweepRow {
    /// The knobs that differ from the scene's own settings, `k=v` joined by spaces, or
    /// "default".
    pub label: String,
    /// Every knob's value, in [`KNOBS`] order.
    pub knobs: Vec<(&'static str, String)>,
    /// The scene's own settings (today's default unless the scene sets knobs).
    pub default: bool,
    pub pareto: bool,
    /// The culling that ran ("none", "tiled", "clustered").
    pub culling_ran: String,
    /// G-buffer + culling + lighting, per repeat.
    pub gpu_ms: Spread,
    pub gbuffer_ms: Spread,
    pub cull_ms: Spread,
    pub lighting_ms: Spread,
    pub max_abs_error: f64,
    pub max_rel_error: f64,
    pub mean_abs_error: f64,
    pub p999_abs_error: f64,
    pub psnr_db: f64,
    pub pixels_compared: u64,
    pub pixels_excluded: u64,
    pub pixels_wrong: u64,
    pub pixels_ill_conditioned: u64,
    /// The largest error ledger of any compared pixel (docs/accuracy.md, "The error ledger").
    pub error_bound_max: f64,
    /// The certified bound of what culling dropped (0 without culling).
    pub bound_max: f64,
    pub bound_violations: u64,
    pub lights_per_pixel_mean: f64,
    pub gbuffer_bytes_per_pixel: u32,
    pub output_bytes_per_pixel: u32,
    /// The `E`s whose plan chose this configuration.
    pub max_error: Vec<MaxError>,
    /// The measured error over each `E` asked (the sweep's `max_errors` order): the largest
    /// over the compared pixels and channels, as `check` measures it.
    pub shares: Vec<(MaxError, f64)>,
    /// Why the configuration could not run (its other fields are then empty).
    pub error: Option<String>,
}

/// The columns before the knobs'.
const LEADING: [&str; 5] = ["label", "default", "pareto", "max_error", "culling_ran"];

/// The measured columns, after the knobs'.
const MEASURED: [&str; 21] = [
    "gpu_ms",
    "gpu_ms_min",
    "gpu_ms_max",
    "gbuffer_ms",
    "cull_ms",
    "lighting_ms",
    "max_abs_error",
    "max_rel_error",
    "mean_abs_error",
    "p999_abs_error",
    "psnr_db",
    "pixels_compared",
    "pixels_excluded",
    "pixels_wrong",
    "pixels_ill_conditioned",
    "error_bound_max",
    "bound_max",
    "bound_violations",
    "lights_per_pixel_mean",
    "gbuffer_bytes_per_pixel",
    "output_bytes_per_pixel",
];

/// The CSV header and the JSON row keys, in order: the leading columns (label, default,
/// pareto, max_error, culling_ran), every knob of [`KNOBS`] in its order, then the measured
/// columns. The one list the header, every row,
/// `sweep.json`'s `columns` and docs/knobs.md's table (tests/docs.rs) are made from; the
/// `share_E` columns and `error` follow.
pub fn columns() -> Vec<&'static str> {
    LEADING
        .into_iter()
        .chain(KNOBS.iter().map(|k| k.name))
        .chain(MEASURED)
        .collect()
}

/// A sweep's rows and what they were measured on.
#[derive(Clone, Debug)]
pub struct SweepReport {
    pub rows: Vec<SweepRow>,
    /// What each `E` asked chose ([`SweepOptions::max_errors`] order).
    pub max_error: Vec<Pick>,
    pub width: u32,
    pub height: u32,
    pub repeats: u32,
    pub device: String,
    /// "exact f64, full image" or "exact f64 at N sampled pixels".
    pub reference: String,
    /// Configurations not rendered because they make the very frame of a row (the same
    /// shaders with the same defines, the same culling): (their label, the row's label).
    pub same_frames: Vec<SameFrame>,
}

/// The column of a row's measured error over `e`.
pub fn share_column(e: MaxError) -> String {
    format!("share_{}", e.name())
}

impl SweepRow {
    /// Its measured error over `e` (NaN where it was not measured against `e`).
    pub fn share(&self, e: MaxError) -> f64 {
        self.shares
            .iter()
            .find(|(x, _)| *x == e)
            .map_or(f64::NAN, |(_, s)| *s)
    }

    /// Whether its measured error meets `e` at every compared pixel.
    pub fn meets(&self, e: MaxError) -> bool {
        self.error.is_none() && self.share(e) <= 1.0
    }

    /// The row as JSON: [`columns`] in order (per-pass spreads as `*_min` / `*_max` too), then
    /// `error`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (k, v) in self.values() {
            m.insert(k.to_string(), v);
        }
        for (name, s) in [
            ("gbuffer_ms", self.gbuffer_ms),
            ("cull_ms", self.cull_ms),
            ("lighting_ms", self.lighting_ms),
        ] {
            m.insert(format!("{name}_min"), finite(s.min));
            m.insert(format!("{name}_max"), finite(s.max));
        }
        for &(e, x) in &self.shares {
            m.insert(share_column(e), finite(x));
        }
        m.insert("error".into(), json!(self.error));
        serde_json::Value::Object(m)
    }

    /// (column, value) for every entry of [`columns`], in its order.
    fn values(&self) -> Vec<(&'static str, serde_json::Value)> {
        columns().into_iter().map(|c| (c, self.value(c))).collect()
    }

    /// The value of one of [`columns`] (null for a knob the row does not hold: a
    /// configuration that could not run).
    fn value(&self, column: &str) -> serde_json::Value {
        match column {
            "label" => json!(self.label),
            "default" => json!(self.default),
            "pareto" => json!(self.pareto),
            "max_error" => json!(self
                .max_error
                .iter()
                .map(|e| e.name())
                .collect::<Vec<_>>()
                .join(" ")),
            "culling_ran" => json!(self.culling_ran),
            "gpu_ms" => finite(self.gpu_ms.median),
            "gpu_ms_min" => finite(self.gpu_ms.min),
            "gpu_ms_max" => finite(self.gpu_ms.max),
            "gbuffer_ms" => finite(self.gbuffer_ms.median),
            "cull_ms" => finite(self.cull_ms.median),
            "lighting_ms" => finite(self.lighting_ms.median),
            "max_abs_error" => finite(self.max_abs_error),
            "max_rel_error" => finite(self.max_rel_error),
            "mean_abs_error" => finite(self.mean_abs_error),
            "p999_abs_error" => finite(self.p999_abs_error),
            "psnr_db" => finite(self.psnr_db),
            "pixels_compared" => json!(self.pixels_compared),
            "pixels_excluded" => json!(self.pixels_excluded),
            "pixels_wrong" => json!(self.pixels_wrong),
            "pixels_ill_conditioned" => json!(self.pixels_ill_conditioned),
            "error_bound_max" => finite(self.error_bound_max),
            "bound_max" => finite(self.bound_max),
            "bound_violations" => json!(self.bound_violations),
            "lights_per_pixel_mean" => finite(self.lights_per_pixel_mean),
            "gbuffer_bytes_per_pixel" => json!(self.gbuffer_bytes_per_pixel),
            "output_bytes_per_pixel" => json!(self.output_bytes_per_pixel),
            knob => self
                .knobs
                .iter()
                .find(|(k, _)| *k == knob)
                .map_or(serde_json::Value::Null, |(_, v)| json!(v)),
        }
    }
}

/// The knob and values of one `KNOB=V1,V2,...`.
fn parse_set(s: &str) -> Result<(&'static Setting, Vec<String>)> {
    let (name, values) = s
        .split_once('=')
        .ok_or_else(|| Error::Invalid(format!("--set {s:?}: expected KNOB=V1,V2,...")))?;
    let k = knob(name.trim())?;
    let values: Vec<String> = values
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
    if values.is_empty() {
        return Err(Error::Invalid(format!("--set {s:?}: no values")));
    }
    Ok((k, values))
}

/// The configurations a sweep renders, the scene's own first. With `sets`, the cross product
/// of their values over the scene's settings (`light_error` and `light_cutoff` both set the
/// budget: given both, their values are one list); without, each knob through its default sweep
/// values alone, where the budget knobs (`light_error`, `light_cutoff`) come with
/// `culling = "tiled"` if the scene does not cull (they change nothing without culling).
/// Duplicates are dropped, and so are configurations that differ only in the budget of
/// `culling = "none"`.
pub fn configurations(base: &RenderSettings, sets: &[String]) -> Result<Vec<RenderSettings>> {
    let mut out = vec![base.clone()];
    let mut push = |mut s: RenderSettings| {
        // Without culling the budget knobs do nothing: such configurations are one.
        if s.culling == Culling::None {
            s.light_budget = base.light_budget;
        }
        if !out.contains(&s) {
            out.push(s);
        }
    };
    if sets.is_empty() {
        for k in &KNOBS {
            for v in k.sweep {
                let mut s = base.clone();
                k.set(&mut s, v)?;
                let budget = matches!(k.name, "light_error" | "light_cutoff");
                if budget && matches!(base.culling, Culling::Auto | Culling::None) {
                    s.culling = Culling::Tiled;
                }
                push(s);
            }
        }
        return Ok(out);
    }
    // light_error and light_cutoff set one value (the budget): given both, their values form
    // one list, each configuration taking one of them.
    let mut dims: Vec<Vec<(&'static Setting, String)>> = Vec::new();
    let mut budget_dim: Option<usize> = None;
    for set in sets {
        let (k, values) = parse_set(set)?;
        let dim: Vec<(&'static Setting, String)> = values.into_iter().map(|v| (k, v)).collect();
        if matches!(k.name, "light_error" | "light_cutoff") {
            if let Some(d) = budget_dim {
                dims[d].extend(dim);
                continue;
            }
            budget_dim = Some(dims.len());
        }
        dims.push(dim);
    }
    let mut product = vec![base.clone()];
    for dim in &dims {
        let mut next = Vec::new();
        for s in &product {
            for (k, v) in dim {
                let mut t = s.clone();
                k.set(&mut t, v)?;
                next.push(t);
            }
        }
        product = next;
    }
    for s in product {
        push(s);
    }
    Ok(out)
}

/// A configuration left out of a sweep, and the label of the row whose frame it makes.
pub type SameFrame = (String, String);

/// The configurations of `sets` ([`configurations`]) on `scene` that make distinct frames,
/// the scene's own first: a knob that does not change this scene's frame (no culling for
/// the budget to act on, no far field for the tree, `auto` resolving to brute force) is not
/// a configuration. Also returns each one left out with the label of the one it equals.
pub fn distinct_configurations(
    ctx: &Context,
    scene: &Scene,
    sets: &[String],
) -> Result<(Vec<RenderSettings>, Vec<SameFrame>)> {
    let base = &scene.render;
    let identity = FrameIdentity::new(ctx, scene);
    let mut same = Vec::new();
    let mut kept: Vec<(RenderSettings, String)> = Vec::new();
    for c in configurations(base, sets)? {
        let id = identity.of(&c);
        match kept.iter().find(|(_, k)| *k == id) {
            Some((first, _)) => same.push((label(base, &c), label(base, first))),
            None => kept.push((c, id)),
        }
    }
    Ok((kept.into_iter().map(|(c, _)| c).collect(), same))
}

/// What makes a configuration's frame on one scene: every shader it compiles with its
/// defines, its culling plan, and whether `auto` may turn the culling off after a frame.
/// Two configurations with one identity render the same image in the same way.
struct FrameIdentity<'a> {
    ctx: &'a Context,
    scene: Scene,
    frame: std::cell::RefCell<Frame>,
}

impl<'a> FrameIdentity<'a> {
    fn new(ctx: &'a Context, scene: &Scene) -> FrameIdentity<'a> {
        FrameIdentity {
            ctx,
            scene: scene.clone(),
            frame: std::cell::RefCell::new(Frame::new(scene).with_knobs_as_given()),
        }
    }

    fn of(&self, settings: &RenderSettings) -> String {
        let mut s = self.scene.clone();
        s.render = settings.clone();
        let mut frame = self.frame.borrow_mut();
        frame.update(&s);
        let plan = crate::plan::Plan::for_frame(&frame);
        let batches = plan.light_batches(self.ctx, &frame);
        let cull = plan.culling(&frame);
        let device = crate::plan::DeviceLimits::of(self.ctx);
        let shaders: Vec<(String, Vec<(String, String)>)> =
            crate::plan::variants(&frame, &plan, &batches, cull.as_ref(), device)
                .into_iter()
                .map(|v| (v.label, v.defines))
                .collect();
        let learns = frame.culling == Culling::Auto && cull.is_some();
        format!("{shaders:?} {cull:?} {learns}")
    }
}

/// The knobs of `s` that differ from `base`, as `k=v`, or "default".
fn label(base: &RenderSettings, s: &RenderSettings) -> String {
    let diff = crate::settings::changed(base, s);
    if diff.is_empty() {
        "default".into()
    } else {
        diff.join(" ")
    }
}

/// Run the sweep of `scene` (validated first).
pub fn sweep(ctx: &Context, scene: &Scene, options: &SweepOptions<'_>) -> Result<SweepReport> {
    scene.validate("scene")?;
    if options.repeats == 0 {
        return Err(Error::Invalid("--repeats must be at least 1".into()));
    }
    if options.sample == Some(0) {
        return Err(Error::Invalid(
            "--sample 0 compares no pixel: give N >= 1 (or leave it out to compare every pixel)"
                .into(),
        ));
    }
    let identity = FrameIdentity::new(ctx, scene);
    let (mut configs, same_frames) = distinct_configurations(ctx, scene, &options.sets)?;
    let mut ids: Vec<String> = configs.iter().map(|c| identity.of(c)).collect();
    // max_error's choices first: each is a row (or marks the row it equals).
    let mut picks = Vec::new();
    if !options.max_errors.is_empty() {
        picks = max_error_picks(ctx, scene, options, &identity, &mut configs, &mut ids)?;
    }
    let total = configs.len();
    let say = |done: usize, what: &str| {
        if let Some(p) = options.progress {
            p(done, total, what);
        }
    };
    let mut r = Renderer::new(ctx)?;
    let result = (|| {
        let frame = Frame::new(scene).with_knobs_as_given();
        let mut settings = CheckSettings::for_frame(&frame);
        // One reference for every row: it computes the knob errors of every row's knobs.
        for config in &configs {
            let needs = crate::knob_error::needs_for(
                &config.knobs,
                &frame.projection,
                frame.width,
                frame.height,
            );
            settings.needs = settings.needs.union(&needs);
        }
        // The reference's pixels: every one, or a sample of those the scene's own settings lit.
        say(0, "f64 reference");
        let mask = match options.sample {
            Some(n) => {
                let out = r.render_frame(ctx, &frame, &read_gbuffer())?;
                Some(sample_mask(&out, n))
            }
            None => None,
        };
        let reference = reference_for(&frame, &settings, None, mask.as_deref());
        let against = Against {
            settings: &settings,
            reference: &reference,
            mask: mask.as_deref(),
            max_errors: &options.max_errors,
        };
        // First each configuration's error (its first render also compiles its pipelines and
        // touches its images), then the timed renders in rounds over every configuration, so
        // that a slow spell of this shared machine spreads over all of them rather than
        // landing on one.
        let mut rows = Vec::with_capacity(total);
        let mut frames = Vec::with_capacity(total);
        for (i, config) in configs.iter().enumerate() {
            let label = label(&scene.render, config);
            say(i, &format!("error: {label}"));
            let (mut row, f) = error_of(ctx, &mut r, scene, config, &against)?;
            row.label = label;
            row.default = i == 0;
            row.max_error = picks
                .iter()
                .filter(|p| p.row == Some(i))
                .map(|p| p.asked)
                .collect();
            frames.push(f);
            rows.push(row);
        }
        let mut times: Vec<[Vec<f64>; 4]> = vec![Default::default(); total];
        for round in 0..options.repeats {
            say(
                total,
                &format!("timing, round {} of {}", round + 1, options.repeats),
            );
            time_round(ctx, &mut r, &frames, &mut times)?;
        }
        for (row, [total, gbuffer, cull, lighting]) in rows.iter_mut().zip(times) {
            row.gpu_ms = Spread::of(total);
            row.gbuffer_ms = Spread::of(gbuffer);
            row.cull_ms = Spread::of(cull);
            row.lighting_ms = Spread::of(lighting);
        }
        say(total, "done");
        mark_pareto(&mut rows);
        // The brightest compared exact value (at most 1), where the plot draws each E.
        let brightest = reference
            .pixels
            .iter()
            .enumerate()
            .filter(|(i, _)| mask.as_ref().is_none_or(|m| m[*i]))
            .map(|(_, p)| p.shaded.lo.min(p.shaded.hi).max_element())
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            .min(1.0);
        for p in &mut picks {
            p.level = p.asked.at(brightest);
            hold_to_front(p, &rows);
        }
        Ok(SweepReport {
            max_error: picks,
            rows,
            same_frames,
            width: frame.width,
            height: frame.height,
            repeats: options.repeats,
            device: ctx.device_name.clone(),
            reference: match &mask {
                Some(m) => format!(
                    "exact f64 at {} sampled pixels",
                    m.iter().filter(|&&b| b).count()
                ),
                None => "exact f64, full image".into(),
            },
        })
    })();
    r.destroy(ctx);
    result
}

/// Each `max_error`'s plan: the row of the configuration it chose, added to `configs` (and
/// its identity to `ids`) unless a row already makes the same frame.
fn max_error_picks(
    ctx: &Context,
    scene: &Scene,
    options: &SweepOptions<'_>,
    identity: &FrameIdentity<'_>,
    configs: &mut Vec<RenderSettings>,
    ids: &mut Vec<String>,
) -> Result<Vec<Pick>> {
    if let Some(p) = options.progress {
        p(0, configs.len(), "max_error: planning");
    }
    let n = configs.len();
    let stage = |what: &str, done: u64, total: u64| {
        if let Some(p) = options.progress {
            let steps = match total > 1 {
                true => format!(" ({done}/{total})"),
                false => String::new(),
            };
            p(0, n, &format!("max_error: {what}{steps}"));
        }
    };
    let plan = PlanOptions {
        cache: options.cache.clone(),
        recalibrate: options.recalibrate,
        progress: None,
        stage: Some(&stage),
    };
    let choices = choose_each(ctx, scene, &options.max_errors, &plan)?;
    let mut picks = Vec::new();
    for (&asked, choice) in options.max_errors.iter().zip(choices) {
        let mut pick = Pick {
            asked,
            row: None,
            kept: false,
            predicted_ms: f64::NAN,
            refused: None,
            fastest_meeting: None,
            ratio: f64::NAN,
            tolerance: f64::NAN,
            level: f64::NAN,
        };
        match choice {
            Ok(c) => {
                let s = c.apply(scene).render;
                // The row that makes the same frame, if one does.
                let id = identity.of(&s);
                let row = ids.iter().position(|x| *x == id).unwrap_or_else(|| {
                    configs.push(s);
                    ids.push(id);
                    configs.len() - 1
                });
                (pick.row, pick.kept) = (Some(row), c.kept);
                pick.predicted_ms = c.chosen.predicted.total_ms;
            }
            // An E no configuration keeps: the sweep goes on and says so.
            Err(Error::Invalid(m)) => pick.refused = Some(m),
            Err(e) => return Err(e),
        }
        picks.push(pick);
    }
    Ok(picks)
}

/// What every row is compared against: the one reference, its pixels and the `E`s.
struct Against<'a> {
    settings: &'a CheckSettings,
    reference: &'a crate::reference::ReferenceImage,
    mask: Option<&'a [bool]>,
    max_errors: &'a [MaxError],
}

/// One configuration's row (its error columns, knobs and bytes) and its frame for the timed
/// rounds (`None`: the device cannot run it, and the row says why).
fn error_of(
    ctx: &Context,
    r: &mut Renderer,
    scene: &Scene,
    config: &RenderSettings,
    against: &Against<'_>,
) -> Result<(SweepRow, Option<Frame>)> {
    let mut s = scene.clone();
    s.render = config.clone();
    s.validate("sweep configuration")?;
    let f = Frame::new(&s).with_knobs_as_given();
    let (mask, es) = (against.mask, against.max_errors);
    let row = r.render_frame(ctx, &f, &read_gbuffer()).map(|out| {
        let c = compare_to(&f, &out, against.settings, against.reference, mask);
        let measured = measured_against(&f, &out, against.reference, mask, es);
        SweepRow {
            shares: es
                .iter()
                .zip(measured)
                .map(|(&e, m)| (e, m.measured_share_max))
                .collect(),
            ..error_row(&c)
        }
    });
    let mut row = match row {
        Ok(row) => row,
        // A configuration the device cannot run is a row that says why, not the end of the
        // sweep.
        Err(e @ (Error::Limit(_) | Error::NoVulkan(_))) => SweepRow {
            error: Some(e.to_string()),
            ..Default::default()
        },
        Err(e) => return Err(e),
    };
    row.knobs = KNOBS.iter().map(|k| (k.name, k.get(config))).collect();
    let plan = crate::plan::Plan::for_frame(&f);
    row.gbuffer_bytes_per_pixel = plan.gbuffer_bytes_per_pixel(&config.knobs);
    row.output_bytes_per_pixel = crate::gpu::formats::hdr_bytes_per_pixel(&config.knobs);
    let runs = row.error.is_none();
    Ok((row, runs.then_some(f)))
}

/// One timed round: every frame that runs rendered once, its image, G-buffer, culling and
/// lighting times added to its `times`.
fn time_round(
    ctx: &Context,
    r: &mut Renderer,
    frames: &[Option<Frame>],
    times: &mut [[Vec<f64>; 4]],
) -> Result<()> {
    for (f, t) in frames.iter().zip(times.iter_mut()) {
        let Some(f) = f else { continue };
        let out = r.render_frame(ctx, f, &RenderOptions::default())?;
        if let Some(tm) = &out.timings {
            let x = [
                tm.image_ms(),
                tm.gbuffer_ms,
                tm.cull_ms,
                tm.lighting_total_ms(),
            ];
            for (v, x) in t.iter_mut().zip(x) {
                v.push(x);
            }
        }
    }
    Ok(())
}

fn read_gbuffer() -> RenderOptions {
    RenderOptions {
        read_gbuffer: true,
        lighting_repeats: 1,
    }
}

/// The error columns of a row, from `check`'s comparison.
fn error_row(c: &crate::check::CheckReport) -> SweepRow {
    let e = &c.end_to_end;
    SweepRow {
        culling_ran: c.culling.culling.to_string(),
        max_abs_error: e.max_abs_error,
        max_rel_error: e.max_rel_error,
        mean_abs_error: e.mean_abs_error(),
        p999_abs_error: e.quantile_abs_error(0.999),
        psnr_db: e.psnr_db(),
        pixels_compared: e.pixels_compared,
        pixels_excluded: e.pixels_excluded,
        pixels_wrong: e.pixels_wrong,
        pixels_ill_conditioned: e.pixels_ill_conditioned,
        error_bound_max: e.ledger.bound_max(),
        bound_max: c.culling.bound_max,
        bound_violations: c.culling.bound_violations,
        lights_per_pixel_mean: c.culling.lights_per_pixel_mean,
        ..Default::default()
    }
}

/// Hold `pick`'s row against the fastest row that measurably meets its `E`.
pub fn hold_to_front(pick: &mut Pick, rows: &[SweepRow]) {
    let Some(chosen) = pick.row.and_then(|i| rows.get(i)) else {
        return;
    };
    let fastest = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.meets(pick.asked) && r.gpu_ms.median.is_finite())
        .min_by(|x, y| x.1.gpu_ms.median.total_cmp(&y.1.gpu_ms.median));
    pick.fastest_meeting = fastest.map(|(i, _)| i);
    let spread = |r: &SweepRow| (r.gpu_ms.max - r.gpu_ms.min) / r.gpu_ms.median;
    if let Some((_, f)) = fastest {
        pick.ratio = chosen.gpu_ms.median / f.gpu_ms.median;
        pick.tolerance = 0.15f64.max(spread(chosen)).max(spread(f));
    }
}

/// Flag the rows no other row beats in both GPU time (median) and max abs error.
pub fn mark_pareto(rows: &mut [SweepRow]) {
    let point = |r: &SweepRow| (r.gpu_ms.median, r.max_abs_error);
    let ok = |r: &SweepRow| {
        r.error.is_none() && r.gpu_ms.median.is_finite() && r.max_abs_error.is_finite()
    };
    let pts: Vec<Option<(f64, f64)>> = rows.iter().map(|r| ok(r).then(|| point(r))).collect();
    for (i, r) in rows.iter_mut().enumerate() {
        r.pareto = pts[i].is_some_and(|(t, e)| {
            !pts.iter().enumerate().any(|(j, o)| {
                j != i && o.is_some_and(|(ot, oe)| ot <= t && oe <= e && (ot < t || oe < e))
            })
        });
    }
}

impl SweepReport {
    /// Every CSV column, in order: [`columns`], one `share_E` per `E` asked, `error`.
    pub fn csv_columns(&self) -> Vec<String> {
        csv_columns(self.max_error.iter().map(|p| p.asked.name()))
    }

    /// The CSV: [`SweepReport::csv_columns`] as its header, then each row of the JSON
    /// ([`SweepReport::to_json`]) with a cell for each (a configuration the device could not
    /// run has empty measurements and its reason under `error`). Made from the JSON, so the
    /// two files cannot disagree.
    pub fn to_csv(&self) -> String {
        csv_of_json(&self.to_json())
    }

    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "width": self.width,
            "height": self.height,
            "repeats": self.repeats,
            "device": self.device,
            "reference": self.reference,
            "time": "GPU ms of the gbuffer, culling and lighting passes (median of the repeats)",
            "columns": self.csv_columns(),
            "rows": self.rows.iter().map(SweepRow::to_json).collect::<Vec<_>>(),
            "max_error": self.max_error.iter().map(|p| p.to_json(&self.rows)).collect::<Vec<_>>(),
            "same_frames": self.same_frames.iter().map(|(a, b)| json!({"configuration": a, "same_frame_as": b})).collect::<Vec<_>>(),
        })
    }

    /// The rows that ran, as the points of the Pareto plot.
    pub fn plot_points(&self) -> Vec<crate::tools::plot::Point> {
        self.rows
            .iter()
            .filter(|r| r.error.is_none() && r.gpu_ms.median.is_finite())
            .map(|r| crate::tools::plot::Point {
                time: r.gpu_ms,
                error: r.max_abs_error,
                label: r.label.clone(),
                default: r.default,
                pareto: r.pareto,
                chosen_for: r.max_error.iter().map(|e| e.name()).collect(),
            })
            .collect()
    }

    /// Each `E` that chose a row, as a mark on the plot.
    pub fn plot_marks(&self) -> Vec<crate::tools::plot::Mark> {
        self.max_error
            .iter()
            .filter(|p| p.row.is_some())
            .map(|p| crate::tools::plot::Mark {
                label: p.asked.name(),
                level: p.level,
            })
            .collect()
    }

    /// The Markdown table `sweep` prints.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| configuration | GPU ms (min-max) | gbuffer | cull | lighting | max abs | p99.9 abs | mean abs | PSNR dB | wrong | G-buffer B/px | |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n",
        );
        for r in &self.rows {
            if let Some(e) = &r.error {
                s.push_str(&format!("| {} | — | | | | | | | | | | {e} |\n", r.label));
                continue;
            }
            let flags = match (r.default, r.pareto) {
                (true, true) => "default, Pareto",
                (true, false) => "default",
                (false, true) => "Pareto",
                _ => "",
            };
            s.push_str(&format!(
                "| {} | {:.1} ({:.1}-{:.1}) | {:.1} | {:.1} | {:.1} | {:.2e} | {:.2e} | {:.2e} | {:.1} | {} | {} | {} |\n",
                r.label,
                r.gpu_ms.median,
                r.gpu_ms.min,
                r.gpu_ms.max,
                r.gbuffer_ms.median,
                r.cull_ms.median,
                r.lighting_ms.median,
                r.max_abs_error,
                r.p999_abs_error,
                r.mean_abs_error,
                r.psnr_db,
                r.pixels_wrong,
                r.gbuffer_bytes_per_pixel,
                flags
            ));
        }
        if !self.same_frames.is_empty() {
            let same: Vec<String> = self
                .same_frames
                .iter()
                .map(|(a, b)| format!("{a} (= {b})"))
                .collect();
            s.push_str(&format!(
                "\nNot rendered, the same frame as a row here (same shaders and defines, same \
                 culling): {}\n",
                same.join("; ")
            ));
        }
        if !self.max_error.is_empty() {
            s.push_str(&self.picks_markdown());
        }
        s
    }

    /// The table of what each `max_error` chose against the fastest row that meets it.
    pub fn picks_markdown(&self) -> String {
        let mut s = String::from(
            "\n| max_error | chosen | plan | predicted ms | measured ms | measured x E | fastest that meets E | its ms | ratio | on the front |\n\
             |---|---|---|---:|---:|---:|---|---:|---:|---|\n",
        );
        for p in &self.max_error {
            let Some(row) = p.row.map(|i| &self.rows[i]) else {
                let why = p.refused.as_deref().unwrap_or("");
                s.push_str(&format!(
                    "| {} | refused: {why} | | | | | | | | |\n",
                    p.asked.name()
                ));
                continue;
            };
            let fastest = p.fastest_meeting.map(|i| &self.rows[i]);
            s.push_str(&format!(
                "| {} | {} | {} | {:.2} | {:.2} | {:.3} | {} | {} | {} | {} |\n",
                p.asked.name(),
                row.label,
                if p.kept {
                    "keeps E"
                } else {
                    "NOT kept (explicit knobs)"
                },
                p.predicted_ms,
                row.gpu_ms.median,
                row.share(p.asked),
                fastest.map_or("none".into(), |r| r.label.clone()),
                fastest.map_or("".into(), |r| format!("{:.2}", r.gpu_ms.median)),
                if p.ratio.is_finite() {
                    format!("{:.2}", p.ratio)
                } else {
                    String::new()
                },
                match (fastest, p.on_front()) {
                    (None, _) => "no row meets E".to_string(),
                    (_, true) => format!("yes (within {:.0}%)", 100.0 * p.tolerance),
                    (_, false) => format!("NO (beyond {:.0}%)", 100.0 * p.tolerance),
                }
            ));
        }
        s
    }

    /// Write `dir/sweep.csv`, `sweep.json`, `pareto.svg` and `pareto.png` (the folder created
    /// if missing), all or none: each through a temporary file, renamed into place once all
    /// four are complete. Returns the paths written.
    pub fn write(&self, dir: &Path, title: &str) -> Result<Vec<PathBuf>> {
        let json = serde_json::to_string_pretty(&self.to_json())
            .map_err(|e| Error::Invalid(format!("sweep.json: {e}")))?;
        let (svg, png) = crate::tools::plot::pareto(
            &self.plot_points(),
            &self.plot_marks(),
            &dir.join("pareto.svg"),
            title,
        )?;
        let files = vec![
            (dir.join("sweep.csv"), self.to_csv().into_bytes()),
            (dir.join("sweep.json"), (json + "\n").into_bytes()),
            (dir.join("pareto.svg"), svg),
            (dir.join("pareto.png"), png),
        ];
        crate::output::write_all_or_nothing(&files)?;
        Ok(files.into_iter().map(|(p, _)| p).collect())
    }
}

/// [`columns`], a `share_E` column for each of `max_errors` (by name), `error`.
fn csv_columns<'a>(max_errors: impl Iterator<Item = String> + 'a) -> Vec<String> {
    columns()
        .into_iter()
        .map(String::from)
        .chain(max_errors.map(|e| format!("share_{e}")))
        .chain(["error".to_string()])
        .collect()
}

/// The CSV of a sweep's JSON (a fresh one or a saved `sweep.json`): the header from the one
/// column list, each row's cell looked up by its column's name (empty where a row lacks it).
pub fn csv_of_json(v: &serde_json::Value) -> String {
    let names = v["max_error"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|p| p["max_error"].as_str().map(String::from));
    let header = csv_columns(names);
    let mut s = header.join(",");
    s.push('\n');
    for r in v["rows"].as_array().into_iter().flatten() {
        let cells: Vec<String> = header
            .iter()
            .map(|c| match (c.as_str(), r.get(c)) {
                // A row that ran has `error` null: an empty cell.
                (_, None) => String::new(),
                (_, Some(x)) => csv_cell(x),
            })
            .collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// The points of a saved `sweep.json` (its rows that ran), to draw its plot again without
/// measuring: `sweep --replot DIR`.
pub fn plot_points_of_json(v: &serde_json::Value) -> Result<Vec<crate::tools::plot::Point>> {
    let bad = |m: String| Error::Invalid(format!("sweep.json: {m}"));
    let rows = v["rows"]
        .as_array()
        .ok_or_else(|| bad("no \"rows\" array".into()))?;
    let mut points = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if r.get("error").is_some_and(|e| !e.is_null() && e != "") {
            continue;
        }
        let num = |k: &str| {
            r[k].as_f64()
                .ok_or_else(|| bad(format!("rows[{i}].{k} is not a number")))
        };
        let flag = |k: &str| r[k].as_bool().unwrap_or(false);
        points.push(crate::tools::plot::Point {
            time: Spread {
                median: num("gpu_ms")?,
                min: num("gpu_ms_min")?,
                max: num("gpu_ms_max")?,
            },
            error: num("max_abs_error")?,
            label: r["label"].as_str().unwrap_or("?").to_string(),
            default: flag("default"),
            pareto: flag("pareto"),
            chosen_for: r["max_error"]
                .as_str()
                .unwrap_or("")
                .split_whitespace()
                .map(str::to_string)
                .collect(),
        });
    }
    Ok(points)
}

/// The `max_error` marks of a saved `sweep.json` (each `E` that chose a row).
pub fn plot_marks_of_json(v: &serde_json::Value) -> Vec<crate::tools::plot::Mark> {
    v["max_error"]
        .as_array()
        .map(|picks| {
            picks
                .iter()
                .filter(|p| !p["row"].is_null())
                .filter_map(|p| {
                    Some(crate::tools::plot::Mark {
                        label: p["max_error"].as_str()?.to_string(),
                        level: p["level"].as_f64()?,
                    })
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Make `dir`'s files again from `dir/sweep.json` without measuring: `sweep.csv` (through
/// [`csv_of_json`], the one column list), `sweep.json`'s `columns`, and the plot
/// (`pareto.svg`, `.png`, titled for the scene called `scene_name` with the size and device the
/// saved sweep names). All or none are written.
pub fn replot(dir: &Path, scene_name: &str) -> Result<Vec<PathBuf>> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => Error::Invalid(format!(
            "{}: no such file (--replot redraws a folder an earlier sweep --out wrote)",
            path.display()
        )),
        _ => Error::Io {
            path: path.clone(),
            source,
        },
    })?;
    let mut v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Output {
        path: path.clone(),
        message: format!("not JSON: {e}"),
    })?;
    plain_saved(&mut v);
    let title = title(
        scene_name,
        v["width"].as_u64().unwrap_or(0),
        v["height"].as_u64().unwrap_or(0),
        v["device"].as_str().unwrap_or("?"),
    );
    let points = plot_points_of_json(&v)?;
    let marks = plot_marks_of_json(&v);
    let (svg, png) = crate::tools::plot::pareto(&points, &marks, &dir.join("pareto.svg"), &title)?;
    let csv = csv_of_json(&v);
    let header: Vec<String> = csv
        .lines()
        .next()
        .unwrap_or_default()
        .split(',')
        .map(String::from)
        .collect();
    v["columns"] = json!(header);
    let json =
        serde_json::to_string_pretty(&v).map_err(|e| Error::Invalid(format!("sweep.json: {e}")))?;
    let files = vec![
        (dir.join("sweep.csv"), csv.into_bytes()),
        (path, (json + "\n").into_bytes()),
        (dir.join("pareto.svg"), svg),
        (dir.join("pareto.png"), png),
    ];
    crate::output::write_all_or_nothing(&files)?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

/// A saved sweep's numbers as this version writes them ([`crate::math::plain`]: `1/1024`,
/// not `0.0009765625`): the knob cells, the `E` names (and their `share_E` keys), and each
/// row's label made again from its knobs against the default row's, as [`label`] makes it.
fn plain_saved(v: &mut serde_json::Value) {
    let number = |t: &str| -> Option<f64> {
        match t.split_once('/') {
            Some((a, b)) => Some(a.trim().parse::<f64>().ok()? / b.trim().parse::<f64>().ok()?),
            None => t.trim().parse().ok(),
        }
    };
    let plain = |t: &str| number(t).map_or(t.to_string(), crate::math::plain);
    let e_name = |t: &str| {
        MaxError::parse_list(t)
            .ok()
            .and_then(|l| l.first().map(|e| e.name()))
            .unwrap_or_else(|| t.to_string())
    };
    let mut renamed: Vec<(String, String)> = Vec::new();
    if let Some(picks) = v["max_error"].as_array_mut() {
        for p in picks {
            if let Some(old) = p["max_error"].as_str().map(String::from) {
                let new = e_name(&old);
                renamed.push((format!("share_{old}"), format!("share_{new}")));
                p["max_error"] = json!(new);
            }
        }
    }
    let Some(rows) = v["rows"].as_array_mut() else {
        return;
    };
    for r in rows.iter_mut() {
        for k in KNOBS.iter() {
            if let Some(t) = r[k.name].as_str().map(String::from) {
                r[k.name] = json!(plain(&t));
            }
        }
        if let Some(t) = r["max_error"].as_str().map(String::from) {
            let names: Vec<String> = t.split_whitespace().map(e_name).collect();
            r["max_error"] = json!(names.join(" "));
        }
        if let Some(o) = r.as_object_mut() {
            for (old, new) in &renamed {
                if let Some(x) = o.remove(old) {
                    o.insert(new.clone(), x);
                }
            }
        }
    }
    let base = rows.iter().find(|r| r["default"] == json!(true)).cloned();
    if let Some(base) = base {
        for r in rows.iter_mut().filter(|r| r["error"].is_null()) {
            let changed: Vec<String> = KNOBS
                .iter()
                .filter_map(|k| {
                    let (b, x) = (base[k.name].as_str()?, r[k.name].as_str()?);
                    (b != x && x != "-").then(|| format!("{}={x}", k.name))
                })
                .collect();
            r["label"] = json!(match changed.is_empty() {
                true => "default".to_string(),
                false => changed.join(" "),
            });
        }
    }
}

/// The title `sweep` gives its plot and its text header.
pub fn title(scene_name: &str, width: u64, height: u64, device: &str) -> String {
    format!("{scene_name}, {width}x{height}: error against GPU time ({device})")
}

/// A CSV cell: numbers and booleans as JSON writes them, strings quoted where needed.
fn csv_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) if s.contains([',', '"', '\n']) => {
            format!("\"{}\"", s.replace('"', "\"\""))
        }
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => String::new(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn row(t: f64, e: f64) -> SweepRow {
        SweepRow {
            gpu_ms: Spread {
                median: t,
                min: t,
                max: t,
            },
            max_abs_error: e,
            ..Default::default()
        }
    }

    #[test]
    fn pareto_keeps_only_the_undominated() {
        let mut rows = vec![
            row(10.0, 1e-5),
            row(5.0, 1e-3),
            row(12.0, 1e-4),
            row(5.0, 1e-3),
            row(20.0, 1e-7),
        ];
        rows[3].error = Some("no".into());
        mark_pareto(&mut rows);
        let p: Vec<bool> = rows.iter().map(|r| r.pareto).collect();
        assert_eq!(p, [true, true, false, false, true]);
    }

    #[test]
    fn configurations_cross_and_default() {
        let base = crate::scene::builtin_scene().render;
        let c = configurations(&base, &["pow=auto,exp2".into(), "tile=4,8".into()]).unwrap();
        // base first; (auto, 8) is the base itself.
        assert_eq!(c.len(), 4);
        assert_eq!(c[0], base);
        let b = [
            "culling=none,tiled".into(),
            "light_cutoff=1/256,1/1024".into(),
        ];
        assert_eq!(configurations(&base, &b).unwrap().len(), 1 + 1 + 2);
        let d = configurations(&base, &[]).unwrap();
        assert!(d.len() > 10 && d[0] == base);
        assert!(d
            .iter()
            .any(|s| s.culling == Culling::Tiled && s.light_budget != base.light_budget));
        assert!(configurations(&base, &["pow=".into()]).is_err());
        assert!(configurations(&base, &["nope=1".into()]).is_err());
        assert!(configurations(&base, &["tile=3".into()]).is_err());
    }

    /// A CSV line's cells (quoted cells as `csv_cell` writes them).
    fn cells(line: &str) -> Vec<String> {
        let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                ('"', _) => quoted = !quoted,
                (',', false) => out.push(std::mem::take(&mut cur)),
                (c, _) => cur.push(c),
            }
        }
        out.push(cur);
        out
    }

    #[test]
    fn every_csv_row_has_a_cell_under_each_header_column_for_every_knob_set() {
        let base = crate::scene::builtin_scene().render;
        // Each knob through its sweep values, and crosses of several.
        let mut sets: Vec<Vec<String>> = KNOBS
            .iter()
            .filter(|k| !k.sweep.is_empty())
            .map(|k| vec![format!("{}={}", k.name, k.sweep.join(","))])
            .collect();
        sets.push(vec![
            "precision=f32,f16".into(),
            "normals=f32,oct16,oct8".into(),
        ]);
        sets.push(vec!["culling=tiled".into(), "far_field=true,false".into()]);
        for max_errors in [vec![], MaxError::parse_list("1/64,8bit").unwrap()] {
            for set in &sets {
                let configs = configurations(&base, set).unwrap();
                let mut rows: Vec<SweepRow> = configs
                    .iter()
                    .map(|c| SweepRow {
                        label: label(&base, c),
                        knobs: KNOBS.iter().map(|k| (k.name, k.get(c))).collect(),
                        error: None,
                        ..row(1.0, 1e-4)
                    })
                    .collect();
                // A configuration that could not run: no knob values, a reason with a comma.
                rows.push(SweepRow {
                    error: Some("refused, \"why\"".into()),
                    ..Default::default()
                });
                let picks: Vec<Pick> = max_errors
                    .iter()
                    .map(|e| Pick {
                        asked: *e,
                        row: Some(0),
                        kept: true,
                        predicted_ms: 1.0,
                        refused: None,
                        fastest_meeting: None,
                        ratio: 1.0,
                        tolerance: 0.15,
                        level: 0.01,
                    })
                    .collect();
                let report = SweepReport {
                    rows,
                    max_error: picks,
                    width: 4,
                    height: 4,
                    repeats: 1,
                    device: "test".into(),
                    reference: "exact".into(),
                    same_frames: vec![],
                };
                let csv = report.to_csv();
                let mut lines = csv.lines();
                let header = cells(lines.next().unwrap());
                assert_eq!(header, report.csv_columns(), "{set:?}");
                let json = report.to_json();
                assert_eq!(json["columns"], json!(header));
                for (r, line) in report.rows.iter().zip(lines) {
                    let c = cells(line);
                    assert_eq!(c.len(), header.len(), "{set:?}: {line}");
                    let at = |name: &str| &c[header.iter().position(|h| h == name).unwrap()];
                    assert_eq!(at("label"), &r.label);
                    for (k, v) in &r.knobs {
                        assert_eq!(at(k), v, "{set:?}: {k}");
                    }
                    assert_eq!(at("error"), &r.error.clone().unwrap_or_default());
                    if r.error.is_none() {
                        assert_eq!(at("gpu_ms"), "1.0");
                        assert_eq!(at("max_abs_error"), "0.0001");
                    }
                }
            }
        }
    }

    #[test]
    fn spread_median() {
        let s = Spread::of(vec![3.0, 1.0, 2.0, 10.0]);
        assert_eq!((s.median, s.min, s.max), (2.5, 1.0, 10.0));
    }
}
