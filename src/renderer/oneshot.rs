//! The one-shot [`render`]: a [`Renderer`] made for one frame and destroyed after it.
//!
//! A host that renders more than once keeps a [`Renderer`] instead (see its documentation):
//! `render` compiles every shader and allocates every buffer each time it is called.

use crate::error::Result;
use crate::frame::Frame;
use crate::scene::Scene;
use crate::vk::Context;

use super::results::{RenderOptions, RenderOutput};
use super::Renderer;

/// Render a scene once (validated first: a library caller may have built it by hand).
pub fn render(ctx: &Context, scene: &Scene, options: &RenderOptions) -> Result<RenderOutput> {
    scene.validate("scene")?;
    render_frame(ctx, &Frame::new(scene), options)
}

/// Render a prepared frame once (lets callers reuse a [`Frame`] for the reference too).
pub fn render_frame(ctx: &Context, frame: &Frame, options: &RenderOptions) -> Result<RenderOutput> {
    let mut r = Renderer::new(ctx)?;
    let out = r.render_frame(ctx, frame, options);
    r.destroy(ctx);
    out
}

/// What a one-shot render spent on first use, measured against a second, warm frame.
#[cfg(feature = "lab")]
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct FirstUse {
    /// The first frame's wall time minus the warm frame's: GLSL compiles, pipeline builds,
    /// the driver's first-use compiles (llvmpipe compiles at the first dispatch, inside the GPU
    /// timestamps) and first allocations.
    pub compile_ms: f64,
    /// The first frame's GPU time (the warm frame's is in the output's timings).
    pub first_gpu_ms: Option<f64>,
    /// GLSL compilations the frame needed.
    pub shader_compiles: u64,
}

/// Render `frame` twice through one renderer and return the second (warm) frame, whose
/// timings are the steady frame's, with what the first use cost. The two frames are the same
/// image; a caller that only wants pixels uses [`render_frame`].
#[cfg(feature = "lab")]
pub fn render_warm(
    ctx: &Context,
    frame: &Frame,
    options: &RenderOptions,
) -> Result<(RenderOutput, FirstUse)> {
    let mut r = Renderer::new(ctx)?;
    let out = (|| {
        let t0 = std::time::Instant::now();
        let first = r.render_frame(ctx, frame, options)?;
        let first_ms = t0.elapsed().as_secs_f64() * 1e3;
        let shader_compiles = r.stats().shader_compiles;
        let t1 = std::time::Instant::now();
        let warm = r.render_frame(ctx, frame, options)?;
        let warm_ms = t1.elapsed().as_secs_f64() * 1e3;
        Ok((
            warm,
            FirstUse {
                compile_ms: (first_ms - warm_ms).max(0.0),
                first_gpu_ms: first.timings.as_ref().map(|t| t.frame_ms),
                shader_compiles,
            },
        ))
    })();
    r.destroy(ctx);
    out
}
