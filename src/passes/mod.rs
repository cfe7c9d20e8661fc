//! The passes of a frame, in the order they run: [`upload`] (changed scene data to the GPU),
//! [`gbuffer`] (raster pass), [`culling`] (per-tile light lists, when the frame culls),
//! [`lighting`] (compute pass), [`readback`] (results to the host).
//!
//! Each pass is an object built once per [`Renderer`](crate::renderer::Renderer): its
//! constructor creates the descriptor and pipeline layouts, `prepare` picks the pipeline
//! variant for the frame from the cache and points its descriptors at the frame's resources,
//! `uses` declares every image and buffer it touches with a named [`Access`], and `record`
//! only records commands. The renderer derives every barrier and layout transition from the
//! declarations ([`crate::vk::access::Tracker`]); no pass writes one. A pass owns what it
//! creates: its layouts in its constructor, anything sized by the frame in `prepare` (which
//! has the frame and `&mut self`), all of it freed in `destroy`; what several passes share
//! (G-buffer targets, scene buffers, culling lists, readback buffers) the renderer owns and
//! hands over in [`FrameIo`]. Whether a pass runs is the plan's decision
//! ([`crate::plan::passes`]), its timestamp span is its `name`. Adding a pass: a new file here
//! implementing [`Pass`], one line in the renderer's pass list, and its id in
//! [`crate::plan::passes::PassId`] (with its decision in `decide`).

use ash::vk;

use crate::error::Result;
use crate::frame::Frame;
use crate::plan::passes::PassId;
use crate::plan::{LightBatches, PassDecision, Shader, ShaderVariant};
use crate::vk::pipelines::{Defines, PipelineCache};
use crate::vk::{Access, Context, ImageRef, Tracker, Use};

pub mod culling;
pub mod gbuffer;
pub mod lighting;
pub mod lighting_culled;
pub mod lighting_f64;
pub mod readback;
mod staged;
pub mod upload;
mod upload_culling;
mod upload_f64;

pub use culling::{CullBuffers, CullIo, CullPass, CullTargets};
pub use gbuffer::{GBufferPass, GBufferTargets};
pub use lighting::LightingPass;
pub use lighting_culled::CulledLightingPass;
pub use lighting_f64::F64LightingPass;
pub use readback::{ReadbackBuffers, ReadbackPass};
pub use upload::{SceneBuffers, UploadPass};

/// Everything the passes of one frame read and write, resolved for that frame.
pub struct FrameIo<'a> {
    pub frame: &'a Frame,
    /// The rendered area (the top-left corner of targets that may be larger).
    pub extent: vk::Extent2D,
    /// What this frame leaves out ([`crate::plan`]); its defines are in `defines`.
    pub plan: crate::plan::Plan,
    /// The G-buffer shaders' defines (the plan's list, [`crate::plan::variants`]).
    pub defines: &'a Defines,
    /// Every shader the frame compiles, with its defines ([`crate::plan::variants`]): a pass
    /// with more than one variant takes each from here by label, deciding none itself.
    pub shaders: &'a [ShaderVariant],
    pub scene: &'a SceneBuffers,
    pub gbuffer: &'a GBufferTargets,
    /// Where the lighting pass writes: the renderer's HDR image or the host's image.
    pub output: ImageRef,
    pub batches: LightBatches,
    /// This frame's light culling and what it fills; `None`: every pixel evaluates every
    /// light.
    pub culling: Option<CullIo<'a>>,
    /// Host-visible copies to fill (submit-and-read-back mode only).
    pub readback: Option<&'a ReadbackBuffers>,
    /// Which passes run this frame ([`crate::plan::passes`]): a pass the plan does not run
    /// gets no commands and no timestamp span.
    pub passes: &'a [PassDecision],
}

impl FrameIo<'_> {
    /// The plan's variant of the shader `which` picks (the first that matches).
    pub fn variant(&self, which: impl Fn(Shader) -> bool) -> Result<&ShaderVariant> {
        self.shaders
            .iter()
            .find(|v| which(v.shader))
            .ok_or_else(|| crate::Error::Internal("the plan has no such shader".into()))
    }
}

/// Records commands and declares accesses: the barrier tracker goes with the command buffer, so
/// a pass that needs a dependency between its own dispatches declares it too.
pub struct Recorder<'a> {
    pub ctx: &'a Context,
    pub cmd: vk::CommandBuffer,
    pub tracker: &'a mut Tracker,
}

impl Recorder<'_> {
    /// Record the barriers that make `uses` safe after everything recorded so far.
    pub fn declare(&mut self, uses: &[Use]) {
        self.tracker.transition(self.ctx, self.cmd, uses);
    }
}

/// One pass of the frame.
pub trait Pass {
    /// Which pass it is (the plan decides by it whether the pass runs).
    fn id(&self) -> PassId;
    /// The name its timestamp span carries ([`PassId::span`]).
    fn name(&self) -> &'static str {
        self.id().span()
    }
    /// Fetch (or build, the first time) the pipeline variant for `io.defines`, and point the
    /// descriptors at this frame's resources. Records nothing.
    fn prepare(&mut self, ctx: &Context, cache: &mut PipelineCache, io: &FrameIo<'_>)
        -> Result<()>;
    /// Every image and buffer the pass touches, and how.
    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use>;
    /// Record the pass's commands (its declared uses are already satisfied). An error (a
    /// resource the frame should have and does not) fails the frame instead of leaving the
    /// pass out.
    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()>;
    /// Destroy what the constructor created. The GPU must be idle.
    fn destroy(&mut self, ctx: &Context);
    /// Whether benchmarks may record this pass several times in a row
    /// ([`crate::renderer::RenderOptions::lighting_repeats`]).
    fn repeatable(&self) -> bool {
        false
    }
}

/// The same access to each of `images`.
pub fn uses_of(images: &[ImageRef], access: Access) -> Vec<Use> {
    images.iter().map(|i| Use::image(i, access)).collect()
}
