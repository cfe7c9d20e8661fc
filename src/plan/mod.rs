//! The plan: every decision about a frame, as pure functions of the frame (and, for batch
//! sizes, of the device's limits), made before anything is recorded. The passes execute it
//! and decide nothing; a test can check any decision without a device.
//!
//! - [`frame_plan`]: what a frame leaves out (light types, terms, folded constants, vertex
//!   lighting, the lighting pass itself, record layouts), from the scene alone;
//! - [`culling`]: whether and how it culls (mode, tiles, budget, `auto`'s cost model);
//! - [`batches`]: how its lights are cut into uniform-buffer batches;
//! - [`defines`]: every `#define` every shader gets;
//! - [`passes`]: which passes run and why;
//! - [`limits`]: what the device cannot render (the renderer and `plan` refuse it alike);
//! - [`report`](mod@report): the shader list and what `deferred-phong plan` prints.
//!
//! Depends on the frame, the GPU layouts and formats ([`crate::gpu`]) and the settings; nothing
//! here imports a pass.

pub mod batches;
pub mod culling;
pub mod defines;
pub mod frame_plan;
pub mod limits;
pub mod passes;
pub mod report;

pub use batches::LightBatches;
pub use culling::{AutoMemory, CullMode, CullPlan};
pub use frame_plan::{Plan, Varying};
pub use passes::PassDecision;
pub use defines::DeviceLimits;
pub use report::{variants, Shader, ShaderVariant};
// What the lab reads of the plan besides what the renderer does.
#[cfg(feature = "lab")]
pub use defines::shader_defines;
#[cfg(feature = "lab")]
pub use frame_plan::{LightTypes, Ranges};
#[cfg(feature = "lab")]
pub use report::{report, shader_variants, PlanReport};
