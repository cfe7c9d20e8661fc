//! What a render is asked for ([`RenderOptions`]) and what it produces ([`RenderOutput`]: the
//! image, the G-buffer when asked, timings, the plan's batches and culling).

use crate::plan::{CullPlan, LightBatches, PassDecision};
use crate::vk::timestamps::SpanTime;

/// What to do besides producing the image.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// Also read the G-buffer back (needed by `check`).
    pub read_gbuffer: bool,
    /// Run the lighting pass this many times (benchmarks); the image is the same each time.
    pub lighting_repeats: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            read_gbuffer: false,
            lighting_repeats: 1,
        }
    }
}

/// The G-buffer as read back, row-major, top row first.
#[derive(Clone, Debug)]
pub struct GBuffer {
    pub position: Vec<[f32; 4]>,
    pub normal: Vec<[f32; 4]>,
    /// Object id + 1 (0: background), primitive id, material, shading model.
    pub ids: Vec<[u32; 4]>,
    pub color: Vec<[f32; 4]>,
}

impl GBuffer {
    /// Whether pixel `i` was lit per fragment (covered, Phong shading): the pixels the lighting
    /// pass and light culling work on.
    pub fn lit_per_fragment(&self, i: usize) -> bool {
        let ids = self.ids[i];
        ids[0] != 0 && ids[3] == crate::gpu::layout::SHADING_PHONG
    }

    /// How many pixels were lit per fragment.
    pub fn lit_pixels(&self) -> u64 {
        (0..self.ids.len())
            .filter(|&i| self.lit_per_fragment(i))
            .count() as u64
    }
}

/// GPU times from timestamp queries, in milliseconds.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Timings {
    /// Every pass, in recording order (the lighting pass once per repeat).
    pub passes: Vec<SpanTime>,
    /// From the start of the first pass to the end of the last.
    pub frame_ms: f64,
    pub gbuffer_ms: f64,
    /// The culling pass (0 without culling).
    pub cull_ms: f64,
    /// One entry per lighting repeat.
    pub lighting_ms: Vec<f64>,
    /// The passes that make the image, every repeat ([`Timings::image_ms`]).
    image_ms: f64,
    /// Which of the renderer's frames these are (0 is its first): with frames in flight the
    /// newest completed frame may be an earlier one than the last recorded.
    pub frame: u64,
}

impl Timings {
    /// The frame's spans, with `decisions` naming the passes whose time is the image's.
    pub fn from_spans(passes: Vec<SpanTime>, frame_ms: f64, decisions: &[PassDecision]) -> Timings {
        let of = |name: &'static str| -> Vec<f64> {
            passes
                .iter()
                .filter(|p| p.name == name)
                .map(|p| p.ms)
                .collect()
        };
        let image = passes
            .iter()
            .filter(|s| decisions.iter().any(|d| d.pass.span() == s.name && d.image_time))
            .map(|s| s.ms)
            .sum::<f64>()
            + 0.0;
        Timings {
            image_ms: image,
            // + 0.0: an empty f64 sum is -0.0.
            gbuffer_ms: of("gbuffer").iter().sum::<f64>() + 0.0,
            cull_ms: of("culling").iter().sum::<f64>() + 0.0,
            lighting_ms: of("lighting"),
            passes,
            frame_ms,
            frame: 0,
        }
    }

    /// One line: the frame and each pass, in ms (what `-v` logs).
    pub fn summary(&self) -> String {
        let passes: Vec<String> = self
            .passes
            .iter()
            .map(|p| format!("{} {:.2}", p.name, p.ms))
            .collect();
        format!("GPU {:.2} ms: {}", self.frame_ms, passes.join(", "))
    }

    /// All lighting dispatches of the frame (every repeat).
    pub fn lighting_total_ms(&self) -> f64 {
        self.lighting_ms.iter().sum::<f64>() + 0.0
    }

    /// The passes that make the image, those the plan marks `image_time`: G-buffer, culling
    /// and lighting (what `check`, `sweep` and `bench specialization` report as GPU time;
    /// upload and readback are transfers).
    pub fn image_ms(&self) -> f64 {
        self.image_ms
    }

    /// The fastest lighting repeat (the least disturbed by other work on a shared machine).
    pub fn lighting_min_ms(&self) -> f64 {
        self.lighting_ms
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

/// The rendered frame: its image, the G-buffer when asked for, its timings, and what it did
/// ([`FrameReport`]).
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct RenderOutput {
    pub width: u32,
    pub height: u32,
    /// Linear HDR RGBA, row-major, top row first.
    pub hdr: Vec<[f32; 4]>,
    /// With [`RenderOptions::read_gbuffer`].
    pub gbuffer: Option<GBuffer>,
    /// `None` where the queue cannot write timestamps.
    pub timings: Option<Timings>,
    /// The frame's diagnostics.
    pub report: FrameReport,
}

/// What a frame did besides its image: how its lights were batched, what overflowed, and
/// with culling the choice it made and the certified bound of what it dropped. A host logs
/// it or ignores it; `check` and the lab read it all.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct FrameReport {
    /// How the lights were split into dispatches.
    pub batches: LightBatches,
    /// Pixels with a channel whose radiance overflowed f32: written as `f32::MAX` (the
    /// shaders saturate instead of writing Inf or NaN).
    pub saturated_pixels: u64,
    /// The culling this frame got (`None`: every pixel evaluated every light).
    pub culling: Option<CullPlan>,
    /// With culling: per pixel the certified bound of what culling dropped (rgb, linear
    /// radiance) and the lights evaluated (a); 0 for pixels lit in the vertex stage.
    pub bound: Option<Vec<[f32; 4]>>,
    /// With culling: light-list entries the frame asked for.
    pub list_entries: u64,
    /// With culling: whether some tile's list did not fit (those tiles used their parent's).
    pub lists_overflowed: bool,
    /// With culling: records the driver's loop limit left no room to cull (llvmpipe's 65,535
    /// loop iterations per shader: `plan::DeviceLimits`); their pixels evaluated their
    /// parent's list, or every light, with nothing dropped.
    pub loop_limited_records: u64,
    /// With the lab's `loop_canary`: culling invocations whose loops passed more than their
    /// loop account charged (0 otherwise, and whenever the account is sound).
    pub loop_account_overruns: u64,
    /// With the light hierarchy (`CullPlan::tree`): its build on the host (ms), its nodes and
    /// bytes on the device, and the far nodes per level-2 record that walked it (mean).
    pub tree: Option<TreeStats>,
}

/// The light hierarchy of a frame ([`FrameReport::tree`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct TreeStats {
    pub tree_ms: f64,
    pub nodes: u64,
    pub tree_bytes: u64,
    pub far_nodes_per_tile_mean: f64,
    /// Of those, the nodes whose expansion went to third order (the group's third moments,
    /// or a leaf's lights each with their K terms), where that bound was the smaller.
    pub far_nodes_third_order_per_tile_mean: f64,
    /// Level-2 records whose walk fell back to testing every light (its arrays or the budget
    /// did not fit).
    pub fallback_tiles: u64,
    /// The light cut of a record that took one (mean over those records): the nodes it left
    /// out whole (dropped, into the far field, or adding exactly 0), and the leaves it opened,
    /// whose lights (32 each) were then tested one by one.
    pub cut_nodes_per_tile_mean: f64,
    pub opened_leaves_per_tile_mean: f64,
    /// Of the fallen-back records, why (one may count under several): a frontier of the
    /// cut (or a wave or stack of the walk) over its array, more opened leaves than the
    /// workgroup holds (`TREE_NEAR`), the driver's loop limit.
    pub fallback_full: u64,
    pub fallback_leaves: u64,
    pub fallback_loop_limit: u64,
    /// The per-pixel cut (`pixel_cut`; else 0): the dispatches its walks took (the driver's
    /// loop limit stops a walk after about 1,000 to 2,300 nodes, and the next dispatch goes
    /// on), and the pixels whose walk was still going at the last of them
    /// (`gpu::layout::PIXEL_WALK_DISPATCHES`; what was left went at its bound).
    pub pixel_walk_dispatches: u64,
    pub pixel_walks_cut_short: u64,
}

impl FrameReport {
    /// The largest certified bound of any pixel and channel (0 without culling).
    pub fn bound_max(&self) -> f32 {
        self.bound.as_ref().map_or(0.0, |b| {
            b.iter()
                .flat_map(|p| p[..3].iter().copied())
                .fold(0.0, f32::max)
        })
    }
}

/// Pixels of `hdr` with a channel at `f32::MAX`, the shaders' saturation value.
pub fn count_saturated(hdr: &[[f32; 4]]) -> u64 {
    hdr.iter().filter(|p| p[..3].contains(&f32::MAX)).count() as u64
}

/// The host twin of the shaders' `saturate_f32`: an Inf of either sign, or a NaN (which only
/// overflowed products make, e.g. when interpolation weights slightly outside [0, 1] meet
/// saturated vertex colours), becomes `f32::MAX`.
#[cfg(feature = "lab")]
pub fn saturate_f32(c: f32) -> f32 {
    if c.is_finite() {
        c
    } else {
        f32::MAX
    }
}
