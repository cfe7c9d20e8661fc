//! The one-shot [`render`]: a [`Renderer`] made for one frame and destroyed after it.
//!
//! A host that renders more than once keeps a [`Renderer`] instead (see its documentation):
//! `render` compiles every shader and allocates every buffer each time it is called.

use crate::error::Result;
use crate::frame::Frame;
use crate::scene::Scene;
use crate::vk::Context;

use super::types::{RenderOptions, RenderOutput};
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
