//! The cost model `max_error` plans with (docs/plans.md, "The cost model"): a frame's GPU time
//! predicted from its work (pixels, lit pixels, lights evaluated per pixel, G-buffer bytes,
//! culling tiles) and per-device coefficients, which a short calibration measures on the
//! device and a cache file keeps per device and driver.
//!
//! The model, per pass:
//! - G-buffer: `pixels x (raster + per_byte x bytes per pixel)` (the attachments written);
//! - lighting, brute force: `tile_factor[tile] x lit x (per_pixel[p] + lights x per_light[p] x
//!   pow_factor[pow])`, `p` the precision;
//! - culled: the culling pass `tiles x lights x per_tile_light`, then the lighting pass
//!   `lit x (per_pixel[p] + kept x per_culled_light x per_light[p] / per_light[f32] x
//!   pow_factor[pow])`, `kept` the lights a culled pixel evaluates (known only once the
//!   culling pass ran: the planner measures it on the frame itself, `tools::max_error`).
//!
//! The calibration renders the benchmark plane (`tools::bench::bench_scene`, every pixel lit
//! per fragment) at [`CAL_WIDTH`] x [`CAL_HEIGHT`] with two light counts per precision, each
//! tile and pow form, a compact G-buffer and two culled frames: 14 small frames, each
//! rendered once untimed (shader compilation), then all timed in interleaved rounds until
//! every one's time repeats ([`measure_rounds`]: the two fastest of at least three rounds
//! within [`STEADY`], at most [`MAX_TIMINGS`]; each timing the fastest of three lighting
//! dispatches), so a slow spell falls on every frame alike. The largest spread left is the
//! model's [`CostModel::spread`], which the planner counts as noise. Its result is
//! cached in `cost-model.json` under the cache folder, one entry per [`DeviceKey`]: another
//! device, driver version or crate version calibrates again.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::renderer::{RenderOptions, RenderOutput, Renderer};
use crate::settings::{Culling, Hdr, LightBudget, Normals, Positions, PowMode, Precision, TILES};
use crate::vk::Context;

/// The calibration frame's size (every pixel lit per fragment).
pub const CAL_WIDTH: u32 = 160;
pub const CAL_HEIGHT: u32 = 120;
/// The calibration's two light counts: the fixed cost per pixel and the cost per light are the
/// intercept and slope through them.
pub const CAL_LIGHTS: [u32; 2] = [8, 136];

/// What a calibration belongs to: it is reused only where all of these are equal.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeviceKey {
    pub device: String,
    pub vendor_id: u32,
    pub device_id: u32,
    pub driver_version: u32,
    pub api_version: u32,
    /// The crate's version: its shaders are part of what was measured.
    pub crate_version: String,
}

impl DeviceKey {
    pub fn of(ctx: &Context) -> DeviceKey {
        let p = &ctx.properties;
        DeviceKey {
            device: ctx.device_name.clone(),
            vendor_id: p.vendor_id,
            device_id: p.device_id,
            driver_version: p.driver_version,
            api_version: p.api_version,
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// Precisions in [`CostModel::per_light`] order.
pub const PRECISIONS: [Precision; 3] = [Precision::F32, Precision::F16, Precision::F64];
/// Pow forms in [`CostModel::pow_factor`] order.
pub const POWS: [PowMode; 4] = [
    PowMode::Auto,
    PowMode::Builtin,
    PowMode::Squaring,
    PowMode::Exp2,
];

/// One device's coefficients (ms). A precision the device lacks has `None`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CostModel {
    pub key: DeviceKey,
    /// G-buffer pass per pixel, and per pixel and byte of its attachments.
    pub raster_per_pixel: f64,
    pub raster_per_byte: f64,
    /// Lighting pass per lit pixel and per light evaluated at a lit pixel, by [`PRECISIONS`].
    pub per_pixel: [Option<f64>; 3],
    pub per_light: [Option<f64>; 3],
    /// The lighting pass at each of [`TILES`] against tile 8.
    pub tile_factor: [f64; 3],
    /// The per-light cost of each of [`POWS`] against `auto` (on a non-integer shininess,
    /// where `auto` is GLSL pow).
    pub pow_factor: [f64; 4],
    /// The culling pass per tile and light; a light a culled pixel evaluates, against one of
    /// the brute-force loop.
    pub per_tile: f64,
    pub per_tile_light: f64,
    pub per_culled_light: f64,
    /// How long the calibration took (wall time, ms).
    pub calibration_ms: f64,
    /// The largest relative spread of any calibration frame's time ([`measure_rounds`]): how far
    /// the machine let a repeated measurement move. Predictions closer than this are ties.
    #[serde(default)]
    pub spread: f64,
}

/// A measurement is steady when its two fastest timings are this close (relative).
pub const STEADY: f64 = 0.05;
/// Timings per measurement at most (at least three).
pub const MAX_TIMINGS: usize = 9;

/// Progress of a long step: (steps done, steps).
pub type Progress<'a> = &'a (dyn Fn(u64, u64) + Sync);

/// What a frame asks of the device, for [`CostModel::predict`].
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Workload {
    pub pixels: f64,
    /// Pixels lit per fragment (the lighting pass's work).
    pub lit: f64,
    /// Non-ambient lights.
    pub lights: f64,
    /// G-buffer attachments and output image, bytes per pixel.
    pub bytes_per_pixel: f64,
    /// With culling: the culling pass's tiles and the lights a lit pixel evaluates.
    pub tiles: f64,
    pub kept: f64,
    /// What the scene's own frame measured against this model (the anchor,
    /// `tools::max_error`): its light types, materials and plan cost what the calibration
    /// plane's do not. 1: the plane's costs.
    pub scale_gbuffer: f64,
    pub scale_lighting: f64,
    /// Per tile size ([`TILES`] order), what the scene's own frame measured of the tile's
    /// cost against the calibration's tile factor (1: the plane's factor holds).
    pub tile_scale: [f64; 3],
}

impl Workload {
    pub fn new(pixels: f64, lit: f64, lights: f64, bytes_per_pixel: f64) -> Workload {
        Workload {
            pixels,
            lit,
            lights,
            bytes_per_pixel,
            tiles: 0.0,
            kept: 0.0,
            scale_gbuffer: 1.0,
            scale_lighting: 1.0,
            tile_scale: [1.0; 3],
        }
    }
}

/// A predicted frame, per pass (ms).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Prediction {
    pub gbuffer_ms: f64,
    pub cull_ms: f64,
    pub lighting_ms: f64,
    pub total_ms: f64,
}

/// The configuration a prediction is for.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    pub precision: Precision,
    pub pow: PowMode,
    pub tile: u32,
    pub culled: bool,
}

fn index<T: PartialEq>(all: &[T], x: &T) -> usize {
    all.iter().position(|a| a == x).unwrap_or(0)
}

impl CostModel {
    /// The predicted GPU time of `config` on `work`; `None` where the device lacks the
    /// precision.
    pub fn predict(&self, config: &Config, work: &Workload) -> Option<Prediction> {
        let p = index(&PRECISIONS, &config.precision);
        let (px, light) = (self.per_pixel[p]?, self.per_light[p]?);
        let (px, light) = (px * work.scale_lighting, light * work.scale_lighting);
        let pow = self.pow_factor[index(&POWS, &config.pow)];
        let gbuffer_ms = work.scale_gbuffer
            * work.pixels
            * (self.raster_per_pixel + self.raster_per_byte * work.bytes_per_pixel);
        let (cull_ms, lighting_ms) = if config.culled {
            // The culled loop's cost per light was measured in f32: other precisions scale it
            // as their brute-force loops scale.
            let f32_light = self.per_light[0].map_or(0.0, |l| l * work.scale_lighting);
            let precision = if f32_light > 0.0 {
                light / f32_light
            } else {
                1.0
            };
            let culled = self.per_culled_light * work.scale_lighting * precision;
            (
                work.tiles * (self.per_tile + work.lights * self.per_tile_light),
                work.lit * (px + work.kept * culled * pow),
            )
        } else {
            let t = index(&TILES, &config.tile);
            let tile = self.tile_factor[t] * work.tile_scale[t];
            (0.0, tile * work.lit * (px + work.lights * light * pow))
        };
        Some(Prediction {
            gbuffer_ms,
            cull_ms,
            lighting_ms,
            total_ms: gbuffer_ms + cull_ms + lighting_ms,
        })
    }

    /// The cached calibration of this device, or a new one (cached where `cache` is a
    /// folder that can be written; `refresh`: calibrate even if one is cached).
    pub fn for_device(
        ctx: &Context,
        cache: Option<&Path>,
        refresh: bool,
    ) -> Result<(CostModel, Source)> {
        CostModel::for_device_with(ctx, cache, refresh, None)
    }

    /// [`CostModel::for_device`], reporting the calibration's frames to `progress`.
    pub fn for_device_with(
        ctx: &Context,
        cache: Option<&Path>,
        refresh: bool,
        progress: Option<Progress<'_>>,
    ) -> Result<(CostModel, Source)> {
        let key = DeviceKey::of(ctx);
        let file = cache.map(|d| d.join(CACHE_FILE));
        let mut cached: Vec<CostModel> = file
            .as_deref()
            .and_then(|f| std::fs::read(f).ok())
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default();
        if !refresh {
            if let Some(m) = cached_for(&cached, &key) {
                return Ok((m.clone(), Source::Cached(file.unwrap_or_default())));
            }
        }
        let model = calibrate_with_progress(ctx, progress)?;
        if model.spread > STEADY {
            log::warn!(
                "cost model: the calibration's timings did not settle (spread {:.0}% after {} \
                 timings; the machine is busy?): plans count predictions within that of each \
                 other as ties; --recalibrate on a quieter machine measures again",
                100.0 * model.spread,
                MAX_TIMINGS
            );
        }
        // Other devices' entries stay; this device's old one (another driver) goes.
        cached.retain(|m| m.key.device != key.device || m.key.vendor_id != key.vendor_id);
        cached.push(model.clone());
        let source = match (&file, cache) {
            (Some(f), Some(dir)) => match std::fs::create_dir_all(dir)
                .map_err(|source| Error::Io {
                    path: dir.to_path_buf(),
                    source,
                })
                .and_then(|_| {
                    let bytes = serde_json::to_vec_pretty(&cached)
                        .map_err(|e| Error::Invalid(format!("cost model: {e}")))?;
                    crate::output::write_atomically(f, &bytes)
                }) {
                Ok(()) => Source::Calibrated(Some(f.clone())),
                Err(e) => {
                    log::warn!("cost model: not cached ({e})");
                    Source::Calibrated(None)
                }
            },
            _ => Source::Calibrated(None),
        };
        Ok((model, source))
    }
}

/// The cached entry for `key`: only one measured on the same device, driver and crate version.
pub fn cached_for<'a>(entries: &'a [CostModel], key: &DeviceKey) -> Option<&'a CostModel> {
    entries.iter().find(|m| m.key == *key)
}

/// The cache file's name in the cache folder.
pub const CACHE_FILE: &str = "cost-model.json";

/// Where a cost model came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    Cached(PathBuf),
    /// Calibrated now (and cached there, if it could be written).
    Calibrated(Option<PathBuf>),
}

impl Source {
    pub fn describe(&self) -> String {
        match self {
            Source::Cached(p) => format!(
                "cached calibration ({}; --recalibrate measures again)",
                p.display()
            ),
            Source::Calibrated(Some(p)) => format!("calibrated now, cached in {}", p.display()),
            Source::Calibrated(None) => "calibrated now (not cached)".into(),
        }
    }
}

/// The default cache folder ([`crate::output::cache_dir`]).
pub fn default_cache_dir() -> Option<PathBuf> {
    crate::output::cache_dir()
}

/// Time several items in interleaved rounds (`sample(k)`: one timing of item `k`, ms): a
/// slow spell of a shared machine then falls on every item alike, instead of on whichever
/// was being measured (what made a plan choose `tile=16` in one run of three). At least three
/// rounds, then until every item's two fastest are within [`STEADY`], at most
/// [`MAX_TIMINGS`]. On a CPU device other work only ever adds time, so the fastest is the
/// estimate. Returns per item the round of its fastest timing and its spread (the two
/// fastest's relative difference; above [`STEADY`]: not steady).
pub fn measure_rounds(
    items: usize,
    mut sample: impl FnMut(usize) -> Result<f64>,
    mut round_done: impl FnMut(usize),
) -> Result<Vec<(usize, f64)>> {
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); items];
    loop {
        for (k, t) in times.iter_mut().enumerate() {
            t.push(sample(k)?);
        }
        let rounds = times.first().map_or(0, Vec::len);
        round_done(rounds);
        let stats: Vec<(usize, f64)> = times
            .iter()
            .map(|t| {
                let mut sorted = t.clone();
                sorted.sort_by(f64::total_cmp);
                let spread = match sorted[0] > 0.0 {
                    true => (sorted[1.min(sorted.len() - 1)] - sorted[0]) / sorted[0],
                    false => 0.0,
                };
                let best = t
                    .iter()
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(b.1))
                    .map_or(0, |(i, _)| i);
                (best, spread)
            })
            .collect();
        let steady = stats.iter().all(|&(_, s)| s <= STEADY);
        if (rounds >= 3 && steady) || rounds >= MAX_TIMINGS || items == 0 {
            return Ok(stats);
        }
    }
}

/// [`measure_rounds`] keeping what each timing produced (`sample(k)` renders item `k`,
/// `ms` reads its time): every item's fastest result, and the largest spread of the items.
pub fn fastest_rounds<T>(
    items: usize,
    mut sample: impl FnMut(usize) -> Result<T>,
    ms: impl Fn(&T) -> f64,
    round_done: impl FnMut(usize),
) -> Result<(Vec<T>, f64)> {
    let mut runs: Vec<Vec<T>> = (0..items).map(|_| Vec::new()).collect();
    let stats = measure_rounds(
        items,
        |k| {
            let v = sample(k)?;
            let t = ms(&v);
            runs[k].push(v);
            Ok(t)
        },
        round_done,
    )?;
    let spread = stats.iter().map(|&(_, s)| s).fold(0.0, f64::max);
    let best = runs
        .into_iter()
        .zip(&stats)
        .map(|(mut v, &(i, _))| v.swap_remove(i))
        .collect();
    Ok((best, spread))
}

/// One calibration frame's times (ms): G-buffer, culling, fastest lighting dispatch.
struct Timed {
    gbuffer: f64,
    cull: f64,
    lighting: f64,
    out: RenderOutput,
}

/// One timed render of `frame` (its lighting dispatched three times, the fastest kept).
fn timed(r: &mut Renderer, ctx: &Context, frame: &Frame) -> Result<Timed> {
    let out = r.render_frame(
        ctx,
        frame,
        &RenderOptions {
            read_gbuffer: false,
            lighting_repeats: 3,
        },
    )?;
    let t = out
        .timings
        .clone()
        .ok_or_else(|| Error::Limit("the cost model needs timestamp queries".into()))?;
    let lighting = t.lighting_min_ms();
    Ok(Timed {
        gbuffer: t.gbuffer_ms,
        cull: t.cull_ms,
        lighting: if lighting.is_finite() { lighting } else { 0.0 },
        out,
    })
}

/// The calibration's frames (what its progress counts).
pub const CAL_FRAMES: u64 = 14;

/// Measure the coefficients on `ctx`'s device.
pub fn calibrate(ctx: &Context) -> Result<CostModel> {
    calibrate_with_progress(ctx, None)
}

/// [`calibrate`], reporting each of its [`CAL_FRAMES`] frames to `progress`.
pub fn calibrate_with_progress(ctx: &Context, progress: Option<Progress<'_>>) -> Result<CostModel> {
    let t0 = std::time::Instant::now();
    let mut r = Renderer::new(ctx)?;
    let result = calibrate_with(ctx, &mut r, progress);
    r.destroy(ctx);
    let mut model = result?;
    model.calibration_ms = t0.elapsed().as_secs_f64() * 1e3;
    log::info!(
        "cost model calibrated in {:.0} ms on {} (spread {:.1}%)",
        model.calibration_ms,
        model.key.device,
        100.0 * model.spread
    );
    Ok(model)
}

fn calibrate_with(
    ctx: &Context,
    r: &mut Renderer,
    progress: Option<Progress<'_>>,
) -> Result<CostModel> {
    let (w, h) = (CAL_WIDTH, CAL_HEIGHT);
    let px = (w * h) as f64;
    let [l0, l1] = CAL_LIGHTS;
    let scene = |lights: u32, edit: &dyn Fn(&mut crate::scene::Scene)| {
        let mut s = crate::tools::bench::bench_scene(lights, w, h);
        // A non-integer shininess: `auto` is GLSL pow, as on scenes whose materials differ.
        for m in &mut s.materials {
            m.shininess = 31.5;
        }
        edit(&mut s);
        Frame::new(&s)
    };
    let none = |_: &mut crate::scene::Scene| {};
    // Every frame first, then each compiled (rendered once untimed: llvmpipe compiles at the
    // first dispatch), then all timed in interleaved rounds (`measure_rounds`).
    let mut frames: Vec<Frame> = Vec::new();
    let mut add = |f: Frame| {
        frames.push(f);
        frames.len() - 1
    };
    // The default frame at the larger light count: f32's second point, tile 8's and `auto`'s
    // time, and the full-size G-buffer, in one measurement.
    let base = add(scene(l1, &none));
    let mut precision_frames = Vec::new();
    for (k, p) in PRECISIONS.iter().enumerate() {
        let supported = match p {
            Precision::F32 => true,
            Precision::F16 => ctx.float16,
            Precision::F64 => ctx.float64,
        };
        if !supported {
            continue;
        }
        let set = |s: &mut crate::scene::Scene| s.render.knobs.precision = *p;
        let a = add(scene(l0, &set));
        let b = match p {
            Precision::F32 => base,
            _ => add(scene(l1, &set)),
        };
        precision_frames.push((k, a, b));
    }
    let tile_frames: Vec<(usize, usize)> = TILES
        .iter()
        .enumerate()
        .filter(|(_, t)| **t != crate::settings::DEFAULT_TILE)
        .map(|(k, t)| (k, add(scene(l1, &|s| s.render.knobs.tile = *t))))
        .collect();
    let pow_frames: Vec<(usize, usize)> = POWS
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, pw)| (k, add(scene(l1, &|s| s.render.knobs.pow = *pw))))
        .collect();
    // The G-buffer's cost per byte: the default attachments against the most compact ones.
    let compact = add(scene(l1, &|s| {
        s.render.knobs.normals = Normals::Oct8;
        s.render.knobs.positions = Positions::Depth;
        s.render.knobs.hdr = Hdr::F16;
    }));
    // Culling: exact tiled culling of lights that all reach every tile keeps every light,
    // so the culled loop's cost per light is measured at a known count.
    let cull = |s: &mut crate::scene::Scene| {
        s.render.culling = Culling::Tiled;
        s.render.light_budget = LightBudget::Error(0.0);
    };
    let few = add(scene(l0, &cull));
    let culled = add(scene(l1, &cull));
    let n = frames.len() as u64;
    // Progress: the compiles, then the rounds (at most MAX_TIMINGS).
    let steps = n + MAX_TIMINGS as u64;
    for (k, f) in frames.iter().enumerate() {
        r.render_frame(ctx, f, &RenderOptions::default())?;
        if let Some(p) = progress {
            p(k as u64 + 1, steps);
        }
    }
    let (mut best, spread) = fastest_rounds(
        frames.len(),
        |k| timed(r, ctx, &frames[k]),
        |t| t.gbuffer + t.cull + t.lighting,
        |round| {
            if let Some(p) = progress {
                p(n + round as u64, steps);
            }
        },
    )?;
    let t = |k: usize| &best[k];
    let mut per_pixel = [None; 3];
    let mut per_light = [None; 3];
    for &(k, a, b) in &precision_frames {
        let (a, b) = (t(a).lighting, t(b).lighting);
        let slope = ((b - a) / ((l1 - l0) as f64 * px)).max(0.0);
        per_light[k] = Some(slope);
        per_pixel[k] = Some((a / px - l0 as f64 * slope).max(0.0));
    }
    let base_t = t(base);
    let mut tile_factor = [1.0; 3];
    for &(k, f) in &tile_frames {
        tile_factor[k] = t(f).lighting / base_t.lighting.max(1e-9);
    }
    let base_light = (base_t.lighting / px - per_pixel[0].unwrap_or(0.0)).max(1e-12);
    let mut pow_factor = [1.0; 4];
    for &(k, f) in &pow_frames {
        pow_factor[k] = ((t(f).lighting / px - per_pixel[0].unwrap_or(0.0)) / base_light).max(0.0);
    }
    let bytes = |f: &Frame| {
        let plan = crate::plan::Plan::for_frame(f);
        plan.gbuffer_bytes_per_pixel(&f.knobs) as f64 + output_bytes(f.knobs.hdr)
    };
    let (b0, b1) = (bytes(&frames[base]), bytes(&frames[compact]));
    let per_byte = ((base_t.gbuffer - t(compact).gbuffer) / (px * (b0 - b1).max(1.0))).max(0.0);
    let raster_per_pixel = (base_t.gbuffer / px - per_byte * b0).max(0.0);
    let (few_t, culled_t) = (t(few), t(culled));
    let tiles = culled_t
        .out
        .report
        .culling
        .map_or(1.0, |c| c.tiles() as f64);
    let kept = mean_kept(&culled_t.out).max(1.0);
    let per_tile_light = ((culled_t.cull - few_t.cull) / (tiles * (l1 - l0) as f64)).max(0.0);
    let per_tile = (few_t.cull / tiles - l0 as f64 * per_tile_light).max(0.0);
    let per_culled_light = ((culled_t.lighting / px - per_pixel[0].unwrap_or(0.0)) / kept).max(0.0);
    best.clear();
    Ok(CostModel {
        key: DeviceKey::of(ctx),
        raster_per_pixel,
        raster_per_byte: per_byte,
        per_pixel,
        per_light,
        tile_factor,
        pow_factor,
        per_tile,
        per_tile_light,
        per_culled_light,
        calibration_ms: 0.0,
        spread,
    })
}

/// Bytes per pixel of the output image.
pub fn output_bytes(hdr: Hdr) -> f64 {
    match hdr {
        Hdr::F32 => 16.0,
        Hdr::F16 => 8.0,
    }
}

/// The mean lights a culled frame's lit pixels evaluated (0 without culling).
pub fn mean_kept(out: &RenderOutput) -> f64 {
    let Some(b) = &out.report.bound else {
        return 0.0;
    };
    let lit: Vec<f64> = b
        .iter()
        .filter(|p| p[3] > 0.0)
        .map(|p| p[3] as f64)
        .collect();
    if lit.is_empty() {
        0.0
    } else {
        lit.iter().sum::<f64>() / lit.len() as f64
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn model() -> CostModel {
        CostModel {
            key: DeviceKey {
                device: "test".into(),
                vendor_id: 1,
                device_id: 2,
                driver_version: 3,
                api_version: 4,
                crate_version: "0".into(),
            },
            raster_per_pixel: 1e-4,
            raster_per_byte: 1e-6,
            per_pixel: [Some(1e-4), None, Some(2e-4)],
            per_light: [Some(1e-5), None, Some(5e-5)],
            tile_factor: [1.5, 1.0, 1.2],
            pow_factor: [1.0, 1.0, 0.9, 1.0],
            per_tile: 0.0,
            per_tile_light: 1e-3,
            per_culled_light: 1.1e-5,
            calibration_ms: 0.0,
            spread: 0.01,
        }
    }

    #[test]
    fn predictions_follow_the_work() {
        let m = model();
        let work = Workload {
            tiles: 4.0,
            kept: 10.0,
            ..Workload::new(1000.0, 800.0, 100.0, 60.0)
        };
        let cfg = |precision, tile, culled| Config {
            precision,
            pow: PowMode::Auto,
            tile,
            culled,
        };
        let brute = m.predict(&cfg(Precision::F32, 8, false), &work).unwrap();
        // 1000 (1e-4 + 60e-6) + 800 (1e-4 + 100 x 1e-5)
        assert!((brute.gbuffer_ms - 0.16).abs() < 1e-12);
        assert!((brute.lighting_ms - 0.88).abs() < 1e-12);
        let four = m.predict(&cfg(Precision::F32, 4, false), &work).unwrap();
        assert!((four.lighting_ms - 1.5 * 0.88).abs() < 1e-12);
        let culled = m.predict(&cfg(Precision::F32, 8, true), &work).unwrap();
        assert!((culled.cull_ms - 0.4).abs() < 1e-12);
        assert!((culled.lighting_ms - 800.0 * (1e-4 + 10.0 * 1.1e-5)).abs() < 1e-12);
        assert!(m.predict(&cfg(Precision::F16, 8, false), &work).is_none());
        let f64 = m.predict(&cfg(Precision::F64, 8, false), &work).unwrap();
        assert!(f64.lighting_ms > brute.lighting_ms);
    }

    #[test]
    fn the_cache_is_keyed_by_device_and_driver() {
        let m = model();
        let entries = vec![m.clone()];
        assert_eq!(cached_for(&entries, &m.key), Some(&m));
        let changed: [fn(&mut DeviceKey); 3] = [
            |k| k.driver_version += 1,
            |k| k.device = "another".into(),
            |k| k.crate_version = "1".into(),
        ];
        for change in changed {
            let mut k = m.key.clone();
            change(&mut k);
            assert!(cached_for(&entries, &k).is_none(), "{k:?}");
        }
        // What the cache file holds reads back as it was written.
        let back: Vec<CostModel> =
            serde_json::from_slice(&serde_json::to_vec(&entries).unwrap()).unwrap();
        assert_eq!(back, entries);
    }
}
