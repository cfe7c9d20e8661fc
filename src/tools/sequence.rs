//! Frame sequences through one [`Renderer`]: `render --frames` and `bench --frames`.
//!
//! Frame k renders [`Scene::at_frame`]`(k)`, through one [`Frame`] updated in place
//! ([`Frame::update`] keeps the vertex data). Wall time is measured around building the frame
//! on the host and rendering it (upload, passes, submit, wait, readback); whatever the caller
//! does with the image (writing a PNG) is outside it. GPU time is the frame's span from its
//! first to its last timestamp. After the first frame the renderer should compile nothing and
//! allocate nothing, and the device memory should stay flat: the report says whether it did.

use std::time::Instant;

use serde::Serialize;

use crate::error::Result;
use crate::frame::Frame;
use crate::renderer::Renderer;
use crate::renderer::{RenderOptions, RenderOutput};
use crate::scene::Scene;
use crate::vk::Context;

/// What a sequence measured (`bench --frames --json` prints it).
#[derive(Clone, Debug, Serialize)]
pub struct SequenceReport {
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    pub lights: usize,
    pub objects: usize,
    pub device: String,
    /// Wall time of frame 0 (shader compilation, pipelines, allocation included).
    pub first_frame_ms: f64,
    /// Median wall time per frame after the first.
    pub steady_frame_ms: f64,
    /// Median GPU time (first to last timestamp of the frame) after the first.
    pub steady_gpu_ms: f64,
    /// Median of (wall - GPU) per frame after the first: the host's share.
    pub steady_host_ms: f64,
    /// steady_host_ms / steady_gpu_ms.
    pub host_over_gpu: f64,
    /// 10th and 90th percentile of the steady wall time, for the spread.
    pub steady_frame_ms_p10: f64,
    pub steady_frame_ms_p90: f64,
    pub shader_compiles_first: u64,
    pub shader_compiles_after_first: u64,
    pub allocations_first: u64,
    pub allocations_after_first: u64,
    pub device_bytes_first: u64,
    pub device_bytes_last: u64,
}

/// Render frames `0..frames` of `scene` through one renderer, handing each image to `each`.
pub fn render_sequence(
    ctx: &Context,
    scene: &Scene,
    frames: u32,
    mut each: impl FnMut(u32, &RenderOutput) -> Result<()>,
) -> Result<SequenceReport> {
    scene.validate("scene")?;
    let frames = frames.max(1);
    if scene.animation.is_none() && frames > 1 {
        log::debug!("the scene has no [animation]: every frame is the same");
    }
    let allocs0 = ctx.allocation_count();
    let mut renderer = Renderer::new(ctx)?;
    let out = run(ctx, &mut renderer, scene, frames, allocs0, &mut each);
    renderer.destroy(ctx);
    out
}

fn run(
    ctx: &Context,
    renderer: &mut Renderer,
    scene: &Scene,
    frames: u32,
    allocs0: u64,
    each: &mut impl FnMut(u32, &RenderOutput) -> Result<()>,
) -> Result<SequenceReport> {
    let mut wall = Vec::with_capacity(frames as usize);
    let mut gpu = Vec::with_capacity(frames as usize);
    let mut after_first = (0u64, 0u64, 0u64);
    let mut frame = Frame::new(scene);
    for k in 0..frames {
        let t0 = Instant::now();
        // Same objects, moved camera and lights: the per-vertex data is kept.
        frame.update(&scene.at_frame(k));
        let out = renderer.render_frame(ctx, &frame, &RenderOptions::default())?;
        wall.push(t0.elapsed().as_secs_f64() * 1e3);
        gpu.push(out.timings.as_ref().map_or(f64::NAN, |t| t.frame_ms));
        if k == 0 {
            after_first = (
                renderer.stats().shader_compiles,
                ctx.allocation_count(),
                ctx.device_bytes(),
            );
        }
        each(k, &out)?;
    }
    let steady = |v: &[f64]| {
        if v.len() > 1 {
            v[1..].to_vec()
        } else {
            v.to_vec()
        }
    };
    let host: Vec<f64> = wall.iter().zip(&gpu).map(|(w, g)| w - g).collect();
    let (sw, sg, sh) = (steady(&wall), steady(&gpu), steady(&host));
    let stats = renderer.stats();
    Ok(SequenceReport {
        frames,
        width: scene.render.width,
        height: scene.render.height,
        lights: scene.lights.len(),
        objects: scene.objects.len(),
        device: ctx.device_name.clone(),
        first_frame_ms: wall[0],
        steady_frame_ms: quantile(&sw, 0.5),
        steady_gpu_ms: quantile(&sg, 0.5),
        steady_host_ms: quantile(&sh, 0.5),
        host_over_gpu: quantile(&sh, 0.5) / quantile(&sg, 0.5),
        steady_frame_ms_p10: quantile(&sw, 0.1),
        steady_frame_ms_p90: quantile(&sw, 0.9),
        shader_compiles_first: after_first.0,
        shader_compiles_after_first: stats.shader_compiles - after_first.0,
        allocations_first: after_first.1 - allocs0,
        allocations_after_first: ctx.allocation_count() - after_first.1,
        device_bytes_first: after_first.2,
        device_bytes_last: ctx.device_bytes(),
    })
}

/// The q-quantile (nearest rank) of `v`; NaN for an empty list.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let i = ((s.len() - 1) as f64 * q).round() as usize;
    s[i.min(s.len() - 1)]
}

impl SequenceReport {
    /// The line `bench frames` prints.
    pub fn summary(&self) -> String {
        format!(
            "{} frames {}x{} on {}: first {:.1} ms; steady {:.2} ms/frame (p10 {:.2}, p90 {:.2}), \
             GPU {:.2} ms, host {:.2} ms ({:.1}% of GPU); after the first frame {} compiles, \
             {} allocations; device memory {} -> {} bytes",
            self.frames,
            self.width,
            self.height,
            self.device,
            self.first_frame_ms,
            self.steady_frame_ms,
            self.steady_frame_ms_p10,
            self.steady_frame_ms_p90,
            self.steady_gpu_ms,
            self.steady_host_ms,
            100.0 * self.host_over_gpu,
            self.shader_compiles_after_first,
            self.allocations_after_first,
            self.device_bytes_first,
            self.device_bytes_last
        )
    }

    /// One JSON object; `out` (the frames' file pattern) is added when given.
    pub fn to_json(&self, out: Option<&str>) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let Some(o) = out {
            v["out"] = serde_json::json!(o);
        }
        v
    }
}

/// How many frames a `render` writes, and what to warn about: the rules of `--frames` against
/// the scene's `[animation]` (docs/cli.md, "Frame sequences").
///
/// - `--frames N` renders frames 0..N; the animation loops, so frames past its `frames`
///   repeat it from frame 0 (warned), and without `[animation]` every frame is the same image
///   (warned).
/// - Without `--frames`, an `--out` with a frame-number pattern (`%d`, `%04d`) renders the
///   animation's `frames` (one frame, warned, without `[animation]`); a plain `--out`
///   renders frame 0 alone.
pub fn frame_count(
    animation: Option<&crate::scene::Animation>,
    requested: Option<u32>,
    out_is_pattern: bool,
) -> (Option<u32>, Vec<String>) {
    let mut warnings = Vec::new();
    let n = match (requested, animation) {
        (Some(n), None) if n > 1 => {
            warnings.push(format!(
                "the scene has no [animation]: the {n} frames are the same image"
            ));
            Some(n)
        }
        (Some(n), Some(a)) if n > a.frames => {
            warnings.push(format!(
                "the animation has {} frames and loops: frames {}..{} repeat it from frame 0",
                a.frames,
                a.frames,
                n - 1
            ));
            Some(n)
        }
        (Some(n), _) => Some(n),
        (None, Some(a)) if out_is_pattern => Some(a.frames),
        (None, None) if out_is_pattern => {
            warnings.push(
                "--out has a frame-number pattern but the scene has no [animation] and no \
                 --frames was given: writing frame 0 alone"
                    .into(),
            );
            Some(1)
        }
        (None, _) => None,
    };
    (n, warnings)
}

#[cfg(test)]
mod tests {
    #[test]
    fn quantiles() {
        let v = [5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(super::quantile(&v, 0.5), 3.0);
        assert_eq!(super::quantile(&v, 0.0), 1.0);
        assert_eq!(super::quantile(&v, 1.0), 5.0);
        assert!(super::quantile(&[], 0.5).is_nan());
    }
}

#[cfg(test)]
mod frame_rule_tests {
    use super::frame_count;
    use crate::scene::Animation;

    #[test]
    fn the_rules_of_frames_against_the_animation() {
        let a = Animation {
            frames: 5,
            ..Default::default()
        };
        assert_eq!(frame_count(Some(&a), None, true), (Some(5), vec![]));
        assert_eq!(frame_count(Some(&a), None, false), (None, vec![]));
        assert_eq!(frame_count(Some(&a), Some(3), true), (Some(3), vec![]));
        let (n, w) = frame_count(Some(&a), Some(8), true);
        assert_eq!(n, Some(8));
        assert!(w[0].contains("loops"), "{w:?}");
        let (n, w) = frame_count(None, Some(4), true);
        assert_eq!(n, Some(4));
        assert!(w[0].contains("no [animation]"), "{w:?}");
        let (n, w) = frame_count(None, None, true);
        assert_eq!(n, Some(1));
        assert_eq!(w.len(), 1);
        assert_eq!(frame_count(None, None, false), (None, vec![]));
    }
}
