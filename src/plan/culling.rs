//! What culling a frame gets: the mode, its tiles and its budget, and `culling = "auto"`'s
//! cost model, as pure functions of the frame (the culling pass executes the result).
//!
//! `auto` ([`cull_plan`]) picks no culling when culling cannot pay: at most
//! [`AUTO_MIN_LIGHTS`] non-ambient lights (the culling pass's fixed cost per tile is about
//! that of evaluating 100 lights at every pixel of the tile), or an exact budget where spot
//! lights are at most 1 - 1/[`CULLED_EVAL_COST`] (9%) of the lights (exact culling removes
//! only cones that miss a tile; "behind every surface of the tile" rarely holds). Otherwise
//! it picks tiled. Clustered is chosen only on request (docs/many-lights.md). A renderer
//! also learns: when an `auto` frame it culled made its pixels evaluate so many lights that
//! culling cost more than brute force (`CULLED_EVAL_COST` times the mean lights per pixel
//! above the light count: a certified budget over a plane of lights, for one), its next
//! [`AUTO_RETRY_FRAMES`] frames of that light count and budget are not culled, after which
//! culling is tried again. It learns from `render_frame`'s read-back and from a host's
//! recorded frames alike (`renderer/many_lights.rs`).

use crate::frame::Frame;
use crate::gpu::layout::{CULL_BUDGET, CULL_CUTOFF, CULL_EXACT};
use crate::scene::Light;
use crate::settings::{Culling, LightBudget};

use super::frame_plan::Plan;

/// `auto` culls only above this many non-ambient lights: culling `tests/scenes/all_features.toml`
/// (43 lights) at 640x480 cost 245 ms, brute force 2 ms per light (lavapipe).
pub const AUTO_MIN_LIGHTS: usize = 128;

/// A culled pixel's light costs this many brute-force light evaluations: both read lights from
/// uniform-buffer batches; the culled loop also loads a list entry per light (measured on
/// lavapipe, 10,000 lights: 1.48 against 1.44 ms per light evaluated at every lit pixel; more,
/// up to 1.7, with tens of lights, where the fixed costs of the list walk show).
pub const CULLED_EVAL_COST: f64 = 1.1;

/// Frames an `auto` renderer lights by brute force after a culled frame that did not pay.
pub const AUTO_RETRY_FRAMES: u64 = 64;

/// What a renderer learned about `auto` for one light count and budget.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AutoMemory {
    /// (lights, budget) it applies to, and the first frame at which culling is tried again.
    pub key: Option<(usize, LightBudget)>,
    pub brute_until_frame: u64,
}

/// What `auto`'s memory keys a frame by, taken when it is recorded (a host's frame is learned
/// from once its fence has passed, when the frame itself is gone).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoKey {
    /// The frame asked for `auto` (only then is anything learned).
    pub auto: bool,
    pub lights: usize,
    pub non_ambient: usize,
    pub budget: LightBudget,
}

impl AutoKey {
    pub fn of(frame: &Frame) -> AutoKey {
        AutoKey {
            auto: frame.culling == Culling::Auto,
            lights: frame.lights.len(),
            non_ambient: frame.non_ambient_lights(),
            budget: frame.light_budget,
        }
    }
}

impl AutoMemory {
    /// Whether `frame` (the renderer's `frame_number`-th) should skip culling.
    pub fn says_brute(&self, frame: &Frame, frame_number: u64) -> bool {
        frame.culling == Culling::Auto
            && self.key == Some((frame.lights.len(), frame.light_budget))
            && frame_number < self.brute_until_frame
    }

    /// Learn from a culled `auto` frame whose pixels evaluated `mean` lights on average.
    pub fn learn(&mut self, frame: &Frame, frame_number: u64, mean: f64) {
        self.learn_key(AutoKey::of(frame), frame_number, mean);
    }

    /// [`AutoMemory::learn`] from the frame's key.
    pub fn learn_key(&mut self, key: AutoKey, frame_number: u64, mean: f64) {
        let lights = key.non_ambient as f64;
        if key.auto && mean * CULLED_EVAL_COST >= lights {
            log::info!(
                "auto culling did not pay ({mean:.0} of {lights} lights per pixel): the next \
                 {AUTO_RETRY_FRAMES} frames light every light"
            );
            self.key = Some((key.lights, key.budget));
            self.brute_until_frame = frame_number + 1 + AUTO_RETRY_FRAMES;
        }
    }
}

/// Depth slices per tile in clustered mode.
pub const CLUSTER_SLICES: u32 = 4;

/// Which lights culling may drop (cull.comp's `mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CullMode {
    /// Only those whose bound is exactly 0 (a cone that misses, beyond range, behind with no
    /// ambient term).
    Exact,
    /// Also any whose own bound is below the cutoff (`light_cutoff`).
    Cutoff,
    /// The smallest bounds first, while their sum stays within the budget (`light_error`).
    Budget,
}

impl CullMode {
    /// The code cull.comp reads (`CULL_EXACT`, `CULL_CUTOFF`, `CULL_BUDGET`).
    pub fn code(self) -> u32 {
        match self {
            CullMode::Exact => CULL_EXACT,
            CullMode::Cutoff => CULL_CUTOFF,
            CullMode::Budget => CULL_BUDGET,
        }
    }
}

/// What culling a frame gets, resolved from its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CullPlan {
    /// `Tiled` or `Clustered` (never `Auto` or `None`).
    pub culling: Culling,
    /// Depth slices per level-2 tile (1 when tiled).
    pub slices: u32,
    /// Which lights may go.
    pub mode: CullMode,
    /// The cutoff, or the whole budget.
    pub limit: f32,
    /// `light_error_relative` (0: none): a tile's budget is `max(limit, relative * lower)`,
    /// `lower` the certified lower bound of its pixels' values.
    pub relative: f32,
    /// Level 2 may replace far lights by the tile's expansion (the `far_field` knob).
    pub far_field: bool,
    /// With the far field, level 2 walks the light hierarchy (the `light_tree` knob).
    pub tree: bool,
    /// Each pixel walks the hierarchy itself instead (the `pixel_cut` knob and conditions;
    /// tiled only).
    pub pixel_cut: bool,
    /// Sides in pixels of a super tile (level 1) and a tile (level 2), as `cull_tiles` picks them.
    pub tile_px: (u32, u32),
    /// Super tiles (level 1) and tiles (level 2) per row and column.
    pub level1: (u32, u32),
    pub level2: (u32, u32),
    /// With the tile cut (`tree`, not `pixel_cut`): the level-2 tiles one culling dispatch
    /// covers, one scratch region each (`SCRATCH_SLOTS`; a whole row at least).
    pub scratch_slots: u32,
}

impl CullPlan {
    /// Level-2 tiles (not slices): the lighting's workgroups, one per tile.
    pub fn tiles(&self) -> u32 {
        self.level2.0 * self.level2.1
    }

    /// Records in the tile buffer: level 1, then level 2 times its slices.
    pub fn records(&self) -> u64 {
        let (a, b) = self.level1;
        let (c, d) = self.level2;
        a as u64 * b as u64 + c as u64 * d as u64 * self.slices as u64
    }
}

/// Whether a culled frame's certified budget may use the far field (level-2 tiles replace
/// far lights by a local expansion whose remainder is bounded; docs/many-lights.md, "Far
/// field"): a certified budget (not exact, not a cutoff), f32 or f16 lighting (the f64 one
/// reads its own light records), and the `far_field` knob.
pub fn far_field(frame: &Frame) -> bool {
    frame.knobs.far_field
        && frame.knobs.precision != crate::settings::Precision::F64
        && !frame.light_budget.is_exact()
        && frame.light_budget.absolute().is_some()
}

/// Whether a culled frame walks the light hierarchy (`gpu::tree`): level 2 leaves out whole
/// nodes (with a certified budget and the far field, far groups join its expansion through
/// their moments; exact and cutoff, nodes that add exactly 0 or whose every light is below
/// the cutoff) and tests only the lights of the leaves it opens, and level 1 does nothing
/// (docs/many-lights.md, "Light hierarchy"). The `light_tree` knob (false by default;
/// `Knobs::light_tree`), for f32 and f16 lighting (the f64 one reads its own light records).
pub fn light_tree(frame: &Frame) -> bool {
    frame.knobs.light_tree && frame.knobs.precision != crate::settings::Precision::F64
}

/// Whether each pixel walks the light hierarchy itself (the `pixel_cut` knob; glsl/pixel_cut.glsl):
/// with [`light_tree`] and the far field, an absolute certified budget (`light_error`; a
/// relative one needs the tiles' lower bounds) and f32 lighting (the walk's light evaluations
/// are f32). The culling pass then writes no tile records, and the culled lighting's walk
/// dispatches do everything (as many as the driver's loop limit makes a walk need, up to
/// `gpu::layout::PIXEL_WALK_DISPATCHES`).
pub fn pixel_cut(frame: &Frame) -> bool {
    frame.knobs.pixel_cut
        && light_tree(frame)
        && far_field(frame)
        && frame.knobs.precision == crate::settings::Precision::F32
        && matches!(frame.light_budget, LightBudget::Error(e) if e > 0.0)
}

/// The culling `frame` gets: `None` to light every pixel with every light.
pub fn cull_plan(frame: &Frame) -> Option<CullPlan> {
    let culling = match frame.culling {
        Culling::Auto => auto_choice(frame),
        c => c,
    };
    let slices = match culling {
        Culling::None | Culling::Auto => return None,
        Culling::Tiled => 1,
        Culling::Clustered => CLUSTER_SLICES,
    };
    let (mode, limit, relative) = match frame.light_budget {
        b if b.is_exact() => (CullMode::Exact, 0.0, 0.0),
        LightBudget::Error(e) => (CullMode::Budget, e as f32, 0.0),
        LightBudget::Relative(e, r) => (CullMode::Budget, e as f32, r as f32),
        LightBudget::Cutoff(t) => (CullMode::Cutoff, t as f32, 0.0),
    };
    let tiles = |px: u32| (frame.width.div_ceil(px), frame.height.div_ceil(px));
    let tile_px = cull_tiles(slices);
    Some(CullPlan {
        culling,
        slices,
        mode,
        limit,
        relative,
        far_field: far_field(frame),
        tree: light_tree(frame),
        pixel_cut: slices == 1 && pixel_cut(frame),
        tile_px,
        level1: tiles(tile_px.0),
        level2: tiles(tile_px.1),
        scratch_slots: scratch_slots(frame),
    })
}

/// Level-2 tiles one culling dispatch walks the hierarchy for: the scratch holds one region
/// each (`plan::defines::tree_scratch_words`), and the host dispatches level 2 in chunks of
/// rows of at most this many tiles (at least one row).
pub const SCRATCH_SLOTS: u32 = 128;

fn scratch_slots(frame: &Frame) -> u32 {
    #[cfg(feature = "lab")]
    if let Some(n) = frame.knobs.lab.scratch_slots {
        return n.max(1);
    }
    let _ = frame;
    SCRATCH_SLOTS
}

/// The cost model of `culling = "auto"` (module documentation).
pub fn auto_choice(frame: &Frame) -> Culling {
    if frame.non_ambient_lights() <= AUTO_MIN_LIGHTS {
        return Culling::None;
    }
    // Exactly, only spot cones are worth culling ("behind every surface" rarely holds for a
    // whole tile), and a culled pixel's light costs CULLED_EVAL_COST batch evaluations: even if
    // every cone missed, culling pays only when spots are more than 1 - 1/CULLED_EVAL_COST (9%)
    // of the lights.
    let exact = frame.light_budget.is_exact();
    let spots = frame
        .lights
        .iter()
        .filter(|l| matches!(l, Light::Spot { .. }))
        .count() as f64;
    let lights = frame.non_ambient_lights() as f64;
    if exact && spots * CULLED_EVAL_COST <= lights * (CULLED_EVAL_COST - 1.0) {
        Culling::None
    } else {
        Culling::Tiled
    }
}

/// Sides of a super tile (level 1) and a tile (level 2) in pixels: tiled 64 and 8, clustered
/// 128 and 16 (its depth slices already cut a tile's box). Measured at 10,000 and 1M lights
/// (`bench --many-lights`): 8-pixel tiles halve the lighting of horizon tiles against 16, and
/// 64-pixel super tiles keep level 2's candidate lists short; clustered with 8-pixel tiles
/// took 2.4x longer (four slices of fixed per-tile costs).
pub fn cull_tiles(slices: u32) -> (u32, u32) {
    if slices > 1 {
        (128, 16)
    } else {
        (64, 8)
    }
}

impl Plan {
    /// The culling `frame` gets under this plan: none without per-fragment pixels, else what
    /// [`cull_plan`] decides (the renderer also consults what `auto` learned).
    pub fn culling(&self, frame: &Frame) -> Option<CullPlan> {
        self.per_fragment.then(|| cull_plan(frame)).flatten()
    }
}
